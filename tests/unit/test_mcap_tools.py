"""recover on truncated files, the streaming scan, and the replay schedule and pacing."""
from __future__ import annotations

import sys
import types

import numpy as np
import pytest
from mcap.reader import make_reader

from antnav.messages import Odometry, Scan
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions
from antnav.tools import replay as replay_mod
from antnav.services.runtime.mcapfile import ScanReport, read_summary, scan_records
from antnav.tools.recover import RecoverError, recover
from antnav.tools.replay import ReplayError, ReplayOptions, replay, rewrite_robot, schedule, topic_selected

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def write_clip(path: str, n: int = 120, chunk_size: int = 2048) -> None:
    rng = np.random.default_rng(1)
    with RecordingWriter(WriterOptions(path, chunk_size=chunk_size), metadata={"robot": "src"}) as w:
        for i in range(n):
            t = T0 + i * 20 * MS
            w.write("antnav/src/scan", Scan(stamp=t, seq=i, angle_min=0.0, angle_increment=0.1, range_min=0.1,
                                            range_max=5.0, ranges=rng.random(64, dtype=np.float32)).encode(), t)
            if i % 3 == 0:
                w.write("antnav/src/odom", Odometry(stamp=t, source_stamp=t, x=float(i), y=0.0, yaw=0.0).encode(),
                        t + MS)


def messages_of(path: str) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as fh:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(fh).iter_messages(log_time_order=False)]


def chunk_contents(path: str) -> list[tuple[int, list[int]]]:
    """(end offset, log times of its messages) of every chunk, from the file's own index."""
    summary = read_summary(path)
    out = []
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        all_msgs = [m for _s, _c, m in reader.iter_messages(log_time_order=False)]
    for ci in summary.chunk_indexes:
        times = sorted(m.log_time for m in all_msgs if ci.message_start_time <= m.log_time <= ci.message_end_time)
        out.append((ci.chunk_start_offset + ci.chunk_length, times))
    return out


def test_recover_keeps_exactly_the_complete_chunks_at_every_cut(tmp_path):
    src = str(tmp_path / "full.mcap")
    write_clip(src, n=60)
    data = open(src, "rb").read()
    chunks = chunk_contents(src)
    assert len(chunks) >= 8
    # every chunk holds a disjoint time range (the writer closes chunks in log-time order)
    ends = [e for e, _ in chunks]
    offsets = set(range(8, len(data) + 1, 97)) | {e + d for e in ends for d in (-1, 0, 1)} | {len(data)}
    cut = str(tmp_path / "cut.mcap")
    out = str(tmp_path / "out.mcap")
    for off in sorted(o for o in offsets if 8 <= o <= len(data)):
        with open(cut, "wb") as fh:
            fh.write(data[:off])
        result = recover(cut, out)
        expected = sorted(t for end, times in chunks if end <= off for t in times)
        got = [t for _topic, t, _d in messages_of(out)]
        assert sorted(got) == expected, off
        assert result.messages == len(expected)
        assert read_summary(out) is not None, off  # the output is indexed
        if off == len(data):
            assert result.report.complete
        elif off < ends[-1]:
            assert not result.report.complete and result.report.stop_reason


def test_recover_keeps_payloads_metadata_and_times(tmp_path):
    src = str(tmp_path / "full.mcap")
    write_clip(src)
    data = open(src, "rb").read()
    cut = str(tmp_path / "cut.mcap")
    with open(cut, "wb") as fh:
        fh.write(data[: int(len(data) * 0.7)])
    out = str(tmp_path / "out.mcap")
    result = recover(cut, out)
    original = {t: (topic, d) for topic, t, d in messages_of(src)}
    kept = messages_of(out)
    assert kept and all(original[t] == (topic, d) for topic, t, d in kept)
    with open(out, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["antnav"]["robot"] == "src"
    text = "\n".join(result.lines())
    assert "kept:" in text and "lost:" in text and str(result.messages) in text


def test_recover_refuses_non_mcap_and_same_file(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCA")  # cut inside the magic
    with pytest.raises(RecoverError, match="not an MCAP"):
        recover(str(bad), str(tmp_path / "o.mcap"))
    src = str(tmp_path / "full.mcap")
    write_clip(src, n=5)
    with pytest.raises(RecoverError, match="different"):
        recover(src, src)


def test_scan_steps_over_a_damaged_chunk_and_reads_on(tmp_path):
    src = str(tmp_path / "full.mcap")
    write_clip(src)
    data = bytearray(open(src, "rb").read())
    chunks = chunk_contents(src)
    start_of_third, end_of_third = chunks[1][0], chunks[2][0]
    data[(start_of_third + end_of_third) // 2] ^= 0xFF  # inside the third chunk
    bad = str(tmp_path / "bad.mcap")
    open(bad, "wb").write(bytes(data))
    report = ScanReport(bad)
    times = [r.log_time for r in scan_records(bad, report) if hasattr(r, "log_time") and hasattr(r, "channel_id")]
    assert report.complete and report.damaged and report.damaged_chunks == 1
    later = [t for _end, ts in chunks[3:] for t in ts]
    assert later and set(later) <= set(times)  # every message after the damage is read
    total = sum(len(ts) for _end, ts in chunks)
    assert total - len(chunks[2][1]) <= len(times) <= total
    assert "damaged chunk" in report.damage_text()


# ---------------------------------------------------------------------------------------- replay
class FakeClock:
    """A monotonic clock: each reading takes 1 us, each sleep ends `oversleep_ns` late."""

    def __init__(self, oversleep_ns: int = 0):
        self.now = 5_000_000_000
        self.oversleep = oversleep_ns
        self.sleeps = 0

    def clock(self) -> int:
        self.now += 1_000
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps += 1
        self.now += int(s * 1e9) + self.oversleep


def test_replay_keeps_spacing_with_absolute_deadlines(tmp_path):
    src = str(tmp_path / "clip.mcap")
    write_clip(src, n=30)
    fake = FakeClock(oversleep_ns=300_000)  # every sleep 0.3 ms late
    sent = []
    result = replay(ReplayOptions(src, rate=2.0), lambda k, p: sent.append((fake.now, k, p)),
                    clock=fake.clock, sleep=fake.sleep)
    original = messages_of(src)
    original.sort(key=lambda x: x[1])
    assert [p for _, _, p in sent] == [d for _, _, d in original]
    t_first = sent[0][0]
    for (when, _k, _p), (_topic, log, _d) in zip(sent, original):
        due = t_first + (log - original[0][1]) / 2.0
        # lateness does not accumulate: each publish is within one oversleep of its own deadline
        assert due - 20_000 <= when <= due + 300_000 + 20_000
    assert result["messages"] == len(original) and 0 < result["max_late_ms"] <= 0.3 + 0.02


def test_replay_start_end_topics_robot_and_loop(tmp_path):
    src = str(tmp_path / "clip.mcap")
    write_clip(src, n=50)  # scans every 20 ms from 0 to 0.98 s, odom every 60 ms
    opts = ReplayOptions(src, topics=("odom",), start_s=0.1, end_s=0.5, robot="dst")
    rows = list(schedule(opts))
    # odom at i = 6, 9, ..., 24 (t = 120 .. 480 ms, +1 ms)
    assert len(rows) == 7
    assert all(k == "antnav/dst/odom" for _o, k, _p in rows)
    assert [o for o, _k, _p in rows] == [i * 60 * MS for i in range(7)]
    fake = FakeClock()
    sent = []
    loop_opts = ReplayOptions(src, topics=("antnav/src/odom",), loop=True, max_speed=True)
    stop = replay_mod.threading.Event()

    def publish(k, p):
        sent.append(k)
        if len(sent) == 40:
            stop.set()

    result = replay(loop_opts, publish, stop=stop, clock=fake.clock, sleep=fake.sleep)
    assert len(sent) == 40 and result["passes"] >= 2 and fake.sleeps == 0  # max speed never sleeps
    with pytest.raises(ReplayError, match="--rate"):
        ReplayOptions(src, rate=0)
    with pytest.raises(ReplayError, match="--end"):
        ReplayOptions(src, start_s=2, end_s=1)
    with pytest.raises(ReplayError, match="--robot"):
        ReplayOptions(src, robot="a/b")


def test_key_helpers():
    assert rewrite_robot("antnav/r1/sim/lidar", "r2") == "antnav/r2/sim/lidar"
    assert rewrite_robot("antnav/r1/scan", None) == "antnav/r1/scan"
    assert rewrite_robot("other/r1/scan", "r2") == "other/r1/scan"
    assert topic_selected("antnav/r1/scan", ())
    assert topic_selected("antnav/r1/scan", ("scan",))
    assert topic_selected("antnav/r1/sim/lidar", ("sim/lidar",))
    assert topic_selected("antnav/r1/sim/lidar", ("antnav/*/sim/**",))
    assert not topic_selected("antnav/r1/scan", ("odom", "antnav/r1/odom"))


def test_replay_hands_stage_mode_to_its_module(monkeypatch):
    calls = []
    fake = types.ModuleType("antnav.tools.stage_replay")
    fake.main = lambda argv: calls.append(list(argv)) or 7
    monkeypatch.setitem(sys.modules, "antnav.tools.stage_replay", fake)
    import antnav.tools

    monkeypatch.setattr(antnav.tools, "stage_replay", fake, raising=False)
    assert replay_mod.main(["clip.mcap", "--stage", "perception"]) == 7
    assert calls == [["clip.mcap", "--stage", "perception"]]


def test_restamping_shifts_every_stamp_field_by_one_offset():
    from antnav.messages import CmdVel, decode_any
    from antnav.tools.replay import restamping

    raw = []
    publish = restamping(lambda k, p: raw.append(p), now_ns=lambda: 5_000_000_000)
    publish("antnav/r/cmd_vel", CmdVel(stamp=1_000, source_stamp=900, scan_stamp=0, v=0.1, omega=0.0).encode())
    publish("antnav/r/cmd_vel", CmdVel(stamp=2_000, source_stamp=1_900, scan_stamp=1_500, v=0.1, omega=0.0).encode())
    publish("antnav/r/junk", b"not msgpack")  # goes out as it is
    assert raw[2] == b"not msgpack"
    first, second = (decode_any(p) for p in raw[:2])
    shift = 5_000_000_000 - 1_000  # the first message goes out stamped now
    assert (first.stamp, first.source_stamp, first.scan_stamp) == (1_000 + shift, 900 + shift, 0)  # 0 stays "none"
    assert (second.stamp, second.source_stamp, second.scan_stamp) == (2_000 + shift, 1_900 + shift, 1_500 + shift)
    assert second.v == 0.1
