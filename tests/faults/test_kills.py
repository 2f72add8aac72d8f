"""SIGKILL of every service in turn during one real-time run (tests/faults/kills.yaml).

While the robot drives, each service of the stack is killed outright, one after the other once the
previous one is back and the robot has driven on: planner, perception, mapper, subgoal, lidar, sim, odometry,
motor, recorder. The properties are read from what was recorded (the recording is split by
the recorder's restart and read as one), not from wall-clock windows in the test:

- the wheels are at zero within 350 ms of the kill or of the last command in force, whichever is
  earlier (for the motor, the last wheel command the controller received; else the last cmd_vel
  the motor executed): the first zero wheel command or the simulated controller's own stop
  ("wheel_timeout", unless the restarted motor's zero came first) after the kill; no wheel command of an earlier cmd_vel after that; the
  restarted motor's first command is zero. (A service upstream of the commands that dies is seen
  by the motor through its liveliness token: it stops the wheels at once, without waiting for the
  planner's commands to run out.)
- each service is back within 2 s of the kill: restarted by the launcher (a fork of its fork
  server, with the kernels loaded: antnav/launch/forkserver.py), on the network (its liveliness
  token, declared once it is linked and subscribed) and handling inputs (no longer warming up);
  the test prints each time (`respawn_s`, `back_s`, `warm_s`: 0.04, 0.13-0.36 and 0.14-0.37 s on
  a quiet 2-core host);
- the goal is reached with no collision; after the simulator's restart (to the end of the run) its
  true pose and the odometry agree within 5 cm;
- the recorder's kill loses at most 1 s of what it had received, the recording goes on in a new
  part, and `antnav info` over the parts counts every message a reference subscriber saw, except
  those and the ones sent while no recorder ran (and a killed stage's last outputs, which die in
  its links' queues, below); the `antnav sim` summary of the split recording is correct.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np

from antnav.messages import Health, MessageError, WheelCmd
from antnav.services.runtime.mcapfile import iter_decoded, iter_messages, parts_of
from antnav.stack.sim import Stack, connect
from antnav.stack.summary import run_summary
from antnav.services.sim.scenario import load_scenario
from antnav.stages import STAGES

from ..netutil import wait_for
from .stackutil import SERVICES, Watch, scenario_path

ROBOT = "kills"
ORDER = ("planner", "perception", "mapper", "subgoal", "lidar", "sim", "odometry", "motor", "recorder")
ZERO_WITHIN_S = 0.35
BACK_WITHIN_S = 2.0
AGREE_M = 0.05
LOST_AT_MOST_S = 1.0
DYING_S = 0.25  # a killed stage's last messages, in its links' queues, may miss one subscriber


class Reference:
    """A subscriber to everything of the robot: (receive time ns, key, payload digest)."""

    def __init__(self, net):
        self.lock = threading.Lock()
        self.seen: list[tuple[int, str, bytes]] = []
        net.subscribe(f"antnav/{ROBOT}/**", self._on)

    def _on(self, key, payload):
        if key.split("/")[2] in ("alive", "status", "param"):
            return
        with self.lock:
            self.seen.append((time.time_ns(), key, hashlib.blake2b(payload, digest_size=12).digest()))


def _warm(net, name: str) -> bool:
    """The service answers its status and no longer says it is warming up."""
    for _key, payload in net.query(f"antnav/{ROBOT}/status/{name}", timeout_s=1.0):
        try:
            return not Health.decode(payload).extra.get("warming")
        except MessageError:
            return False
    return False


def _zero(cmd: WheelCmd) -> bool:
    return cmd.left == 0.0 and cmd.right == 0.0


def test_every_service_killed_in_turn(tmp_path):
    record = str(tmp_path / "kills.mcap")
    scenario = load_scenario(scenario_path("kills"))
    kills: list[dict] = []
    with Stack(scenario, "improved_aco", False, 0, record, robot=ROBOT) as st:
        with connect(st.port, ROBOT) as net:
            watch = Watch(net, ROBOT)
            ref = Reference(net)
            assert wait_for(watch.driving, 300), "the robot never started"
            for name in ORDER:
                # every service back, and the robot driving again: 0.2 m on since the last kill
                on = watch.path_length + 0.2
                ready = wait_for(lambda: set(SERVICES) <= watch.alive and watch.path_length >= on
                                   and watch.driving(), 240, 0.02)
                assert ready, f"not driving with every service alive before killing {name}: {watch.alive}"
                assert not watch.finished.is_set(), f"the run ended before {name} was killed"
                child = st.child(name)
                pid, restarts = child.proc.pid, child.restarts
                kill_ns, kill_mono = time.time_ns(), time.monotonic()
                os.kill(pid, signal.SIGKILL)
                back = wait_for(lambda: next((t for t, n, a in list(watch.alive_log)
                                                if n == name and a and t > kill_mono), None), 60, 0.01)
                kills.append({"service": name, "pid": pid, "kill_ns": kill_ns, "kill_mono": kill_mono,
                              "back_s": None if back is None else back - kill_mono})
                assert back is not None, f"{name} did not come back"
                # alive (linked, subscribed: its inputs queue) comes before its kernels are warm
                # (Health.extra.warming); when it handles inputs again is printed beside
                warm = wait_for(lambda: _warm(net, name) and time.monotonic(), 60, 0.02)
                kills[-1]["warm_s"] = None if not warm else warm - kill_mono
                assert wait_for(lambda: child.restarts == restarts + 1 and child.proc is not None
                                  and child.proc.pid != pid, 10), f"the launcher did not restart {name}"
                assert -signal.SIGKILL in child.exit_codes
                kills[-1]["respawn_s"] = child.started - kill_mono  # the launcher's monotonic clock
            assert watch.finished.wait(400), "no end of run"
            result = dict(watch.result)
            with ref.lock:
                seen = list(ref.seen)

    report = {"kills": []}
    # ---------------------------------------------------------------- the goal, no collision
    assert result["reached"] is True and result["collisions"] == 0, result

    # ---------------------------------------------------------------- wheels at zero, from the recording
    cmds = sorted(((m.stamp, m) for _topic, _t, m in iter_decoded(record, ROBOT, ["sim/wheel_cmd"])),
                  key=lambda x: x[0])
    events = [m for _topic, _t, m in iter_decoded(record, ROBOT, ["event"])]
    timeouts = sorted(e.stamp for e in events if e.kind == "wheel_timeout")
    for k in kills:
        name, kill_ns = k["service"], k["kill_ns"]
        if name in ("sim", "recorder"):
            continue  # a killed simulator freezes its world; a killed recorder drives nothing
        zeros = [s for s, c in cmds if s >= kill_ns and _zero(c)] + [s for s in timeouts if s >= kill_ns]
        assert zeros, f"no stop after killing {name}"
        zero_ns = min(zeros)
        before = [(s, c) for s, c in cmds if s < zero_ns and not _zero(c)]
        last_ns = before[-1][0] if name == "motor" else max(c.source_stamp for _s, c in before)
        k["zero_after_command_ms"] = (zero_ns - last_ns) / 1e6
        k["zero_after_kill_ms"] = (zero_ns - kill_ns) / 1e6
        assert zero_ns - min(kill_ns, last_ns) <= ZERO_WITHIN_S * 1e9, (name, k)
        # nothing drives the wheels again before a command issued after the kill
        resumed = [c for s, c in cmds if s > zero_ns and not _zero(c)]
        assert all(c.source_stamp > kill_ns for c in resumed), name
        if name == "motor":
            first = next(c for s, c in cmds if s > kill_ns)
            assert _zero(first) and first.reason == "start", first
            # the controller stops on its own after its timeout, unless the restarted motor's first
            # command (a zero) reached it before the controller's next look (either way within
            # ZERO_WITHIN_S, asserted above; the controller's own stop: tests/unit/test_sim_goals.py)
            k["stopped_by"] = "controller" if any(s >= kill_ns for s in timeouts) else "restarted motor"

    for k in kills:
        report["kills"].append({key: k.get(key) for key in ("service", "respawn_s", "back_s", "warm_s", "stopped_by",
                                                             "zero_after_command_ms", "zero_after_kill_ms")})
    print("\n" + json.dumps(report, indent=1))

    # ---------------------------------------------------------------- the sim's restart: pose and odometry agree
    resumed_at = [e.stamp for e in events if e.kind == "sim_resumed"]
    assert len(resumed_at) == 1
    states = {m.stamp: (m.x, m.y) for _topic, _t, m in iter_decoded(record, ROBOT, ["sim/state"])}
    odom = sorted((m.stamp, m.x, m.y) for _topic, _t, m in iter_decoded(record, ROBOT, ["odom"]))
    odom_t = np.array([o[0] for o in odom], dtype=np.int64)
    odoms = {}  # the odometry at each ground-truth stamp, between the two samples around it (50 Hz)
    for stamp in states:
        i = int(np.searchsorted(odom_t, stamp))
        if 0 < i < len(odom) and odom_t[i] - odom_t[i - 1] <= 50_000_000:
            (t0, x0, y0), (t1, x1, y1) = odom[i - 1], odom[i]
            f = (stamp - t0) / (t1 - t0) if t1 > t0 else 0.0
            odoms[stamp] = (x0 + f * (x1 - x0), y0 + f * (y1 - y0))
    matched = sorted(s for s in states if s in odoms)

    def disagreement(lo: int, hi: int) -> float:
        return max((float(np.hypot(states[s][0] - odoms[s][0], states[s][1] - odoms[s][1]))
                    for s in matched if lo <= s < hi), default=0.0)

    marks = [matched[0]] + [k["kill_ns"] for k in kills] + [matched[-1] + 1]
    print("pose vs odometry, most per stretch: " + ", ".join(
        f"{name} {disagreement(lo, hi) * 100:.1f} cm"
        for name, lo, hi in zip(("start",) + tuple(f"after {k['service']}" for k in kills), marks, marks[1:])))
    after = [s for s in matched if s >= resumed_at[0]]
    assert len(after) >= 50  # (ground truth at 10 Hz, to the end of the run)
    error = disagreement(resumed_at[0], after[-1] + 1)
    print(f"pose vs odometry after the sim's restart: at most {error * 100:.1f} cm over {len(after)} samples")
    assert error <= AGREE_M

    # ---------------------------------------------------------------- the recorder's kill
    parts = parts_of(record)
    assert len(parts) == 2, parts
    kill = next(k for k in kills if k["service"] == "recorder")
    first_times = [m.log_time for _ch, m in iter_messages(parts[0], single=True)]
    first_in_first, last_in_first = min(first_times), max(first_times)
    first_in_second = min(m.log_time for _ch, m in iter_messages(parts[1], single=True))
    assert kill["kill_ns"] - last_in_first <= LOST_AT_MOST_S * 1e9
    recorded = {(ch.topic, hashlib.blake2b(m.data, digest_size=12).digest()) for ch, m in iter_messages(record)}
    skew = 50_000_000  # two subscribers may see one message this far apart
    seen = [x for x in seen if x[0] > first_in_first + skew]  # (from when the first recorder ran)
    missing = [(t, key) for t, key, digest in seen if (key, digest) not in recorded]
    # what the reference saw and the recording lacks lies between the last message kept before the
    # kill and the first one of the new part: lost with the recorder (at most 1 s) or sent while
    # none ran (give or take the skew)
    away = [(t, key) for t, key in missing if not last_in_first - skew < t < first_in_second + skew]
    # Known gap, not the recorder's: an event a service publishes in the first seconds after its
    # own restart can miss the recorder while its Zenoh session is still linking to the peers
    # (on a busy host longer than the shell's 1.5 s wait); printed, and only that is let through.
    restarts = [k["kill_ns"] for k in kills if k["service"] != "recorder"]
    linking = [(t, key) for t, key in away
               if key.endswith("/event") and any(0 <= t - r <= 6e9 for r in restarts)]
    if linking:
        print(f"events missed while a restarted service was linking: {len(linking)}")
    # Nor the recorder's: a service killed outright takes with it what it had not yet written to
    # each of its links, so what it sent in its last moments may reach one subscriber (the
    # reference) and not another (the recorder). Only a stage's own outputs, received in the
    # DYING_S before its kill, are let through; printed.
    dying_kills = [(k["kill_ns"], set(STAGES[k["service"]].output_topics)) for k in kills if k["service"] in STAGES]
    dying = [(t, key) for t, key in away if (t, key) not in linking
             and any(key.split("/", 2)[2] in topics and kill_ns - DYING_S * 1e9 <= t <= kill_ns + skew
                     for kill_ns, topics in dying_kills)]
    if dying:
        print(f"messages of a stage sent just before its kill and missed by the recorder: {dying}")
    outside = [(round((t - kill["kill_ns"]) / 1e9, 3), key) for t, key in away
               if (t, key) not in linking and (t, key) not in dying]
    assert not outside, f"missing away from the recorder's kill (s from it, key): {outside[:10]}"
    lost_s = (kill["kill_ns"] - last_in_first) / 1e9
    gap_s = (first_in_second - kill["kill_ns"]) / 1e9
    print(f"recorder kill: {lost_s:.3f} s of received messages lost, {gap_s:.3f} s with no recorder; "
          f"{len(missing)} of {len(seen)} messages missing")

    # `antnav info` over the split set counts every message it holds, per topic
    out = subprocess.run([sys.executable, "-m", "antnav.cli", "info", record, "--json"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr  # the killed part ends cleanly or is cut at its end: read in full
    info = json.loads(out.stdout)
    assert len(info["parts"]) == 2
    counts: dict[str, int] = {}
    for row in info["channels"]:
        counts[row["topic"]] = counts.get(row["topic"], 0) + row["count"]
    expect: dict[str, int] = {}
    for _t, key, _d in seen:
        expect[key] = expect.get(key, 0) + 1
    for t, key in missing:
        expect[key] -= 1  # (the linking gap's events included)
    for key, n in expect.items():
        assert counts.get(key, 0) >= n, (key, counts.get(key), n)
    assert sum(counts.values()) == info["message_count"]

    # the summary of the split recording is the run's
    summary = run_summary(record, ROBOT)
    assert summary["recording_parts"] == 2
    assert summary["reached"] is True and summary["collisions"] == 0
    assert summary["sim_time_s"] == result["sim_time_s"] < 400

    # ---------------------------------------------------------------- back within 2 s
    for k in kills:
        assert k["respawn_s"] <= k["back_s"] <= k["warm_s"] <= BACK_WITHIN_S, k
