"""The recorder as a program over Zenoh on loopback: zero loss at 1 kHz, and a SIGKILL it recovers from.

Every party is a new program (subprocess, never a fork), Zenoh peers on 127.0.0.1 with explicit
endpoints and multicast scouting off. The sender is the transport benchmark's sender role: it
waits for the recorder's liveliness token, then publishes numbered 720-beam scans
(seq = 0, 1, ...) with Service.publish at absolute deadlines.
"""
from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys

import pytest
from mcap.reader import make_reader

from antnav.messages import Scan
from antnav.services.runtime.mcapfile import McapFileError, ScanReport, read_summary, scan_records
from tests.netutil import wait_for, wait_received

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def program(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
            p.communicate(timeout=10)


def scans_in(path: str) -> list[tuple[int, int, int]]:
    """(seq, stamp, log time) of every scan, in file order."""
    with open(path, "rb") as fh:
        return [(Scan.decode(m.data).seq, Scan.decode(m.data).stamp, m.log_time)
                for _s, c, m in make_reader(fh).iter_messages(log_time_order=False) if c.topic.endswith("/scan")]


def flushed_messages(path: str) -> int:
    if not os.path.exists(path):
        return 0
    report = ScanReport(path)
    try:
        for _ in scan_records(path, report):
            pass
    except McapFileError:
        return 0  # not even the magic is on disk yet
    return report.messages


def start_pair(tmp_path, robot: str, count: int, rate: float, recorder_args=()):
    port = free_port()
    start_pair.port = port
    out = str(tmp_path / f"{robot}.mcap")
    net = ["--robot", robot, "--multicast", "off"]
    rec = program("-m", "antnav.services.recorder.service", out, *recorder_args, *net, "--listen", f"tcp/127.0.0.1:{port}")
    send = program("-m", "antnav.bench.transport", "--role", "antnav-send", "--count", str(count),
                   "--rate", str(rate), "--topic", "scan", "--wait-for", "recorder", "--timeout", "15",
                   *net, "--connect", f"tcp/127.0.0.1:{port}")
    return out, rec, send


def test_10000_messages_at_1khz_recorded_without_loss(tmp_path):
    out, rec, send = start_pair(tmp_path, f"zl{os.getpid()}", 10000, 1000.0)
    try:
        s_out, s_err = send.communicate(timeout=40)
        assert send.returncode == 0, s_err[-2000:]
        sent = json.loads(s_out.strip().splitlines()[-1])["steps"][0]
        assert sent["sent"] == 10000
        assert wait_received(start_pair.port, f"zl{os.getpid()}", 10000), "the recorder did not receive everything"
        rec.send_signal(signal.SIGTERM)
        r_out, r_err = rec.communicate(timeout=20)
        assert rec.returncode == 0, r_err[-2000:]
    finally:
        stop(send, rec)
    # the scans, and the services' parameters (Events "params": the sender's own and the recorder's)
    counts = [int(n) for n in re.findall(r"received (\d+), written (\d+), dropped (\d+)", r_out)[0]]
    assert counts[0] >= 10000 and counts[1] >= counts[0] and counts[2] == 0, r_out
    rows = scans_in(out)
    assert [seq for seq, _s, _t in rows] == list(range(10000))  # every number once, in order
    assert all(b[2] >= a[2] for a, b in zip(rows, rows[1:]))  # log time never goes back

    info = subprocess.run([sys.executable, "-m", "antnav.tools.info", out, "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=30)
    assert info.returncode == 0, info.stderr
    d = json.loads(info.stdout)
    (ch,) = [c for c in d["channels"] if c["topic"].endswith("/scan")]
    assert d["indexed"] and d["message_count"] == 10000 + sum(c["count"] for c in d["channels"] if c is not ch)
    assert ch["schema"] == "antnav.Scan" and ch["count"] == 10000
    # the rate info reports is the file's own arithmetic (how fast the sender managed is the bench's figure)
    span = (ch["last_ns"] - ch["first_ns"]) / 1e9
    assert span > 0 and ch["rate_hz"] == pytest.approx((10000 - 1) / span, rel=1e-3)
    assert d["metadata"]["antnav"]["robot"] == f"zl{os.getpid()}"


def test_sigkill_leaves_a_file_recover_gets_a_gap_free_prefix(tmp_path):
    flush = 0.5
    out, rec, send = start_pair(tmp_path, f"kl{os.getpid()}", 2500, 500.0, ("--flush-period", str(flush)))
    try:
        # wait until a good part of the run is flushed to disk, then kill the recorder outright
        # (flushed counts every message, the few events too; the scans are counted below)
        assert wait_for(lambda: flushed_messages(out) >= 600, 60), "nothing was flushed"
        assert send.poll() is None, "the sender finished before the kill"
        rec.send_signal(signal.SIGKILL)
        rec.communicate(timeout=10)
    finally:
        stop(send, rec)
    assert read_summary(out) is None  # killed: no summary, the seeking reader has nothing to go on

    fixed = str(tmp_path / "fixed.mcap")
    res = subprocess.run([sys.executable, "-m", "antnav.tools.recover", out, fixed], cwd=ROOT,
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    assert "kept:" in res.stdout and "lost:" in res.stdout
    rows = scans_in(fixed)
    assert len(rows) > 500
    seqs = [seq for seq, _s, _t in rows]
    assert seqs == list(range(len(seqs)))  # a gap-free prefix of what was sent
    # how much a kill loses (up to the flush period) is a timing figure: docs/recording.md

    info = subprocess.run([sys.executable, "-m", "antnav.tools.info", fixed, "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=30)
    d = json.loads(info.stdout)
    (ch,) = [c for c in d["channels"] if c["topic"].endswith("/scan")]
    assert d["indexed"] and ch["count"] == len(rows)
    assert ch["rate_hz"] == pytest.approx((len(rows) - 1) / ((ch["last_ns"] - ch["first_ns"]) / 1e9), rel=1e-3)
    assert d["metadata"]["antnav"]["robot"] == f"kl{os.getpid()}"
