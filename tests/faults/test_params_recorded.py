"""A service started by hand with `antnav run SERVICE --param k=v`, recorded: stage replay of that
recording takes the parameters from it and reports 0 mismatches.

Perception runs as a program with two parameters away from their defaults; a recorder program
records it; the test's session feeds it the scans and odometry of a golden clip. The recording then
holds the service's effective parameters (its own Event "params" at start, and the answer it gave
the recorder), and `antnav replay --stage perception` over it matches every grid, where the same
replay with a default parameter does not.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from antnav.messages.keys import topic_key
from antnav.services.runtime.mcapfile import iter_decoded, iter_messages
from antnav.tools.stage_replay import run_stage

from ..netutil import endpoint, free_port, router, spawn, stop, wait_for
from .cliutil import run_cli

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "recordings" / "default-realtime.mcap"


def test_a_service_run_by_hand_is_replayed_with_its_recorded_parameters(tmp_path):
    robot, port = f"params{os.getpid()}", free_port()
    out = str(tmp_path / "perception.mcap")
    net_flags = ["--robot", robot, "--mode", "peer", "--connect", endpoint(port), "--listen", "tcp/127.0.0.1:0",
                 "--multicast", "off"]
    inputs = [(ch.topic.rsplit("/", 1)[-1], m.data) for ch, m in iter_messages(str(CLIP))
              if ch.topic.split("/", 2)[-1] in ("scan", "odom")]
    scans = sum(1 for topic, _ in inputs if topic == "scan")
    with router(port, robot) as net:
        grids = []
        net.subscribe(topic_key(robot, "grid"), lambda _k, p: grids.append(p))
        recorder = spawn([sys.executable, "-m", "antnav.cli", "record", out, *net_flags], str(tmp_path / "rec.log"))
        perception = None
        try:
            assert wait_for(lambda: net.alive(f"antnav/{robot}/alive/recorder"), 60)
            perception = spawn([sys.executable, "-m", "antnav.cli", "run", "perception", *net_flags,
                                "--clock", "stamps", "--max-age", "0", "--param", "safety_distance=0.35",
                                "--param", "max_range=1.25", "--param", "pairing=wait"], str(tmp_path / "per.log"))
            assert wait_for(lambda: net.alive(f"antnav/{robot}/alive/perception"), 120)
            time.sleep(0.5)  # (routes from this session to the new one)
            for topic, payload in inputs:
                net.publish(topic_key(robot, topic), payload)
                time.sleep(0.002)
            assert wait_for(lambda: len(grids) >= scans - 1, 60), (len(grids), scans)
        finally:
            if perception is not None:
                assert stop(perception, timeout=30) == 0
            assert stop(recorder, timeout=30) == 0
    announced = [m for _t, _l, m in iter_decoded(out, robot, ["event"]) if m.kind == "params" and m.source == "perception"]
    assert announced and json.loads(announced[0].data["params"]) == {
        "safety_distance": 0.35, "max_range": 1.25, "pairing": "wait"}
    report = run_stage(out, "perception")
    assert report["outputs"] >= scans - 1 and report["mismatches"] == 0 and report["ok"], report["first_mismatch"]
    res = run_cli("replay", out, "--stage", "perception", timeout=300)
    assert res.returncode == 0 and "0 mismatch" in res.stdout, res.stdout + res.stderr
    # the parameters matter: with the default safety distance the grids differ
    assert run_stage(out, "perception", overrides=["safety_distance=0.2"])["mismatches"] > 0
