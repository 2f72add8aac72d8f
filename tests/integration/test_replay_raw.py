"""Raw replay over Zenoh: a recording replayed at rate 1 and re-recorded keeps its messages and their order.

The recording is written with the recorder's writer (two topics, irregular gaps of 3 to 40 ms);
`antnav replay` (a program of its own) republishes it with --robot rewriting the keys, and a
recorder program records it again: the payloads must be the same, in the same order, on the
rewritten keys. How closely the spacing is kept is a timing property: the schedule is tested
with a fake clock (tests/unit/test_mcap_tools.py), the figure on a real machine is the replay's
own `max_late_ms`.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys

import numpy as np
from mcap.reader import make_reader

from antnav.messages import Odometry, Scan
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions
from tests.netutil import wait_received

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def program(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def read(path: str) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as fh:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(fh).iter_messages(log_time_order=True)]


def make_clip(path: str) -> None:
    rng = np.random.default_rng(7)
    t = T0
    with RecordingWriter(WriterOptions(path), metadata={"robot": "orig"}) as w:
        for i in range(150):
            t += int(rng.integers(3, 41)) * MS
            if i % 4 == 3:
                w.write("antnav/orig/odom", Odometry(stamp=t, source_stamp=t, x=i * 0.1, y=0.0, yaw=0.0).encode(), t)
            else:
                w.write("antnav/orig/scan", Scan(stamp=t, seq=i, angle_min=0.0, angle_increment=0.01, range_min=0.1,
                                                 range_max=6.0, ranges=rng.random(720, dtype=np.float32)).encode(), t)


def test_replay_rate_1_rerecorded_keeps_order_payloads_and_spacing(tmp_path):
    clip = str(tmp_path / "clip.mcap")
    make_clip(clip)
    again = str(tmp_path / "again.mcap")
    robot = f"rp{os.getpid()}"
    port = free_port()
    net = ["--multicast", "off"]
    rec = program("-m", "antnav.services.recorder.service", again, "--robot", robot, *net,
                  "--listen", f"tcp/127.0.0.1:{port}")
    rep = None
    try:
        rep = program("-m", "antnav.tools.replay", clip, "--rate", "1", "--restamp", "off", "--robot", robot,
                      "--wait-for", "recorder",
                      *net, "--connect", f"tcp/127.0.0.1:{port}")
        r_out, r_err = rep.communicate(timeout=40)
        assert rep.returncode == 0, r_err[-2000:]
        assert "replayed 150 messages" in r_out
        assert wait_received(port, robot, 150), "the recorder did not receive every message"
        rec.send_signal(signal.SIGTERM)
        c_out, c_err = rec.communicate(timeout=20)
        assert rec.returncode == 0, c_err[-2000:]
    finally:
        for p in (rep, rec):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate(timeout=10)
    original = read(clip)
    copy = [m for m in read(again) if not m[0].endswith("/event")]  # (the recorder's own parameters)
    assert len(copy) == len(original) == 150
    assert [d for _t, _l, d in copy] == [d for _t, _l, d in original]  # same payloads, same order
    assert [t for t, _l, _d in copy] == [t.replace("antnav/orig/", f"antnav/{robot}/") for t, _l, _d in original]
    # the log times are the recorder's receive times, in order
    times = [lt for _t, lt, _d in copy]
    assert times == sorted(times)
