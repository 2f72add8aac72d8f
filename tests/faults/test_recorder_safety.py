"""Recording safety: no overwrite unless asked, one recorder per path, a restart goes on in a new part.

Recorders are programs (`antnav record`) on loopback; the test's own session publishes numbered
scans. A second recorder on the first one's path is refused with one line and exit code 2, and the
first one's file is intact (every scan, in order, indexed).
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np
import pytest

from antnav.messages import Health, Scan
from antnav.messages.keys import status_key, topic_key
from antnav.services.recorder.service import RecorderParams, RecordingLock, first_part_for
from antnav.services.runtime.mcapfile import iter_messages, parts_of, read_summary
from antnav.services.runtime.mcapwriter import RecordingError, RecordingWriter, WriterOptions
from antnav.tools.info import describe

from ..netutil import endpoint, free_port, router, spawn, stop, wait_for
from .cliutil import assert_one_line_error, call_cli, run_cli


def record_cmd(out: str, port: int, robot: str, *extra: str) -> list[str]:
    return ["record", out, "--robot", robot, "--mode", "peer", "--connect", endpoint(port),
            "--listen", "tcp/127.0.0.1:0", "--multicast", "off", *extra]


def scan(seq: int) -> bytes:
    return Scan(stamp=time.time_ns(), seq=seq, angle_min=0.0, angle_increment=0.01, range_min=0.1, range_max=8.0,
                ranges=np.full(360, 1.5, np.float32)).encode()


def written(net, robot: str) -> int:
    for _k, payload in net.query(status_key(robot, "recorder"), timeout_s=1.0):
        return int(Health.decode(payload).extra.get("written", 0))
    return 0


def test_a_second_recorder_on_the_same_path_is_refused_and_the_first_file_is_intact(tmp_path):
    robot, port = f"lock{os.getpid()}", free_port()
    out = str(tmp_path / "one.mcap")
    with router(port, robot) as net:
        first = spawn([sys.executable, "-m", "antnav.cli", *record_cmd(out, port, robot)],
                      str(tmp_path / "first.log"))
        try:
            assert wait_for(lambda: net.alive(f"antnav/{robot}/alive/recorder"), 60), "the first recorder did not start"
            for i in range(100):
                net.publish(topic_key(robot, "scan"), scan(i))
            second = run_cli(*record_cmd(out, port, robot), timeout=120)
            assert_one_line_error(second.stderr, second.returncode, 2, "another recorder")
            # and a launch whose recorder would write there is refused before it starts
            profile = tmp_path / "p.yaml"
            profile.write_text(f"robot: {robot}\nzenoh: {{router: tcp/127.0.0.1:{free_port()}}}\n"
                               f"services:\n  recorder: {{params: {{path: {out}, overwrite: true}}}}\n")
            code, _out, err = call_cli("launch", str(profile))
            assert_one_line_error(err, code, 2, "another recorder")
            for i in range(100, 200):
                net.publish(topic_key(robot, "scan"), scan(i))
            assert wait_for(lambda: written(net, robot) >= 200, 60)
        finally:
            assert stop(first, timeout=30) == 0
    assert read_summary(out) is not None
    seqs = [Scan.decode(m.data).seq for ch, m in iter_messages(out) if ch.topic.endswith("/scan")]
    assert seqs == list(range(200))
    assert not os.path.exists(out + ".lock")  # let go at a clean stop


def test_an_existing_recording_is_not_overwritten_unless_asked(tmp_path):
    out = tmp_path / "old.mcap"
    out.write_bytes(b"an earlier recording")
    (tmp_path / "old.1.mcap").write_bytes(b"and its second part")
    port = free_port()
    res = run_cli(*record_cmd(str(out), port, "ow", "--duration", "1"), timeout=120)
    assert_one_line_error(res.stderr, res.returncode, 2, "exists")
    assert out.read_bytes() == b"an earlier recording"
    res = run_cli(*record_cmd(str(out), port, "ow", "--duration", "1", "--overwrite"), timeout=120)
    assert res.returncode == 0, res.stderr
    assert describe(str(out))["indexed"] and not (tmp_path / "old.1.mcap").exists()  # replaced, parts too


def test_a_recorder_restarted_in_the_same_launcher_run_goes_on_in_the_next_part(tmp_path):
    path = str(tmp_path / "run.mcap")
    params = RecorderParams(path=path)
    first = RecordingLock(path, "run-A")
    assert first_part_for(params, first, "run-A") == 0
    open(path, "wb").write(b"part 0, cut short")  # what a killed recorder leaves
    os.close(first._fd)  # the process dies: the kernel lets go of the lock, the lock file stays
    again = RecordingLock(path, "run-A")
    assert again.previous["session"] == "run-A" and first_part_for(params, again, "run-A") == 1
    # a restart goes on even where the recording was to be overwritten at its start
    assert first_part_for(RecorderParams(path=path, overwrite=True), again, "run-A") == 1
    assert os.path.exists(path)
    with pytest.raises(RecordingError, match="another recorder"):
        RecordingLock(path, "run-A")  # held by `again`
    again.release()
    other = RecordingLock(path, "run-B")  # another launcher run (or a recorder started by hand)
    with pytest.raises(RecordingError, match="exists"):
        first_part_for(params, other, "run-B")
    other.release()
    assert parts_of(path) == [path]


def test_a_split_recording_reads_as_one(tmp_path):
    """run.mcap, run.1.mcap, run.2.mcap ...: info, the readers and the replay schedule see one recording."""
    from antnav.tools.replay import ReplayOptions, schedule

    path = str(tmp_path / "split.mcap")
    with RecordingWriter(WriterOptions(path, split_size_bytes=4096)) as w:
        for i in range(150):
            w.write("antnav/s/scan", scan(i), 1_000_000_000 + i * 10_000_000)
    assert len(w.paths) >= 3 and parts_of(path) == w.paths
    assert [Scan.decode(m.data).seq for _ch, m in iter_messages(path)] == list(range(150))
    info = describe(path)
    assert info["message_count"] == 150 and len(info["parts"]) == len(w.paths)
    assert len(list(schedule(ReplayOptions(path, max_speed=True)))) == 150
    # a part read on its own is just that part
    assert sum(1 for _ in iter_messages(w.paths[1], single=True)) < 150
