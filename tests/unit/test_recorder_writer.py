"""The MCAP writer of the recorder, read back with `antnav info`'s describe() and the mcap reader."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
from mcap.reader import make_reader

from antnav.messages import Odometry, Scan
from antnav.services.runtime.mcapwriter import (UNKNOWN_SCHEMA, RecordingWriter, WriterOptions, peek_header, schema_for,
                                      split_path)
from antnav.tools.info import describe, main as info_main

T0 = 1_700_000_000_000_000_000  # ns
MS = 1_000_000


def scan(i: int, stamp: int, ranges=None) -> bytes:
    r = np.full(720, 2.0, np.float32) if ranges is None else ranges
    return Scan(stamp=stamp, seq=i, angle_min=0.0, angle_increment=0.0087, range_min=0.1, range_max=8.0,
                ranges=r).encode()


def odom(stamp: int) -> bytes:
    return Odometry(stamp=stamp, source_stamp=stamp, x=1.0, y=2.0, yaw=0.5).encode()


def read_all(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        return [(s, c, m) for s, c, m in reader.iter_messages(log_time_order=False)]


@pytest.fixture
def recording(tmp_path):
    """1000 scans at 100 Hz (10 ms), an odom every 10th scan (10 Hz), one garbage payload on odom."""
    path = str(tmp_path / "rec.mcap")
    with RecordingWriter(WriterOptions(path, chunk_size=16 * 1024), metadata={"robot": "r1", "params": {"k": 3}}) as w:
        for i in range(1000):
            t = T0 + i * 10 * MS
            w.write("antnav/r1/scan", scan(i, t - 2 * MS), t)
            if i % 10 == 0:
                w.write("antnav/r1/odom", odom(t), t + 1)
        w.write("antnav/r1/odom", b"\x01not msgpack map", T0 + 5 * MS)
    assert w.written == 1101 and w.unknown == 1
    return path


def test_info_reads_back_counts_rates_duration_and_channels(recording):
    info = describe(recording)
    assert info["indexed"] is True
    assert info["message_count"] == 1101
    assert info["start_ns"] == T0
    assert info["end_ns"] == T0 + 999 * 10 * MS
    assert info["duration_s"] == pytest.approx(9.99)
    rows = {(c["topic"], c["schema"]): c for c in info["channels"]}
    assert set(rows) == {("antnav/r1/scan", "antnav.Scan"), ("antnav/r1/odom", "antnav.Odometry"),
                         ("antnav/r1/odom", UNKNOWN_SCHEMA)}
    assert rows[("antnav/r1/scan", "antnav.Scan")]["count"] == 1000
    # 999 intervals of 10 ms, 99 intervals of 100 ms
    assert rows[("antnav/r1/scan", "antnav.Scan")]["rate_hz"] == pytest.approx(100.0)
    assert rows[("antnav/r1/odom", "antnav.Odometry")]["rate_hz"] == pytest.approx(10.0)
    assert rows[("antnav/r1/odom", UNKNOWN_SCHEMA)]["count"] == 1
    for row in info["channels"]:
        assert row["schema_encoding"] == "jsonschema"
        assert row["message_encoding"] == "msgpack"
    assert info["types"] == {"antnav.Scan": 1000, "antnav.Odometry": 100, UNKNOWN_SCHEMA: 1}
    assert info["chunks"]["count"] > 1
    assert info["chunks"]["compression"] == {"zstd": info["chunks"]["count"]}
    assert info["metadata"]["antnav"]["robot"] == "r1"
    assert json.loads(info["metadata"]["antnav"]["params"]) == {"k": 3}


def test_messages_carry_stamp_sequence_and_the_types_json_schema(recording):
    msgs = read_all(recording)
    scans = [(s, c, m) for s, c, m in msgs if c.topic == "antnav/r1/scan"]
    schema = json.loads(scans[0][0].data)
    assert schema == json.loads(json.dumps(Scan.json_schema()))
    assert [m.sequence for _, _, m in scans] == list(range(1, 1001))
    for _s, _c, m in scans[:50]:
        decoded = Scan.decode(m.data)
        assert m.publish_time == decoded.stamp == m.log_time - 2 * MS
    unknown = [m for s, c, m in msgs if s.name == UNKNOWN_SCHEMA]
    assert len(unknown) == 1 and unknown[0].data == b"\x01not msgpack map"
    assert unknown[0].publish_time == unknown[0].log_time  # no stamp to peek: log time stands in


def test_info_cli_json_output(recording, capsys):
    assert info_main([recording, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["message_count"] == 1101
    assert info_main([recording]) == 0
    text = capsys.readouterr().out
    assert "antnav/r1/scan" in text and "100.00 Hz" in text


def test_info_on_a_file_without_summary_says_so_and_scans(recording, tmp_path, capsys):
    data = open(recording, "rb").read()
    cut = str(tmp_path / "cut.mcap")
    with open(cut, "wb") as fh:
        fh.write(data[: len(data) // 2])
    info = describe(cut)
    assert info["indexed"] is False
    assert "antnav recover" in info["note"]
    assert 0 < info["message_count"] < 1101
    assert info["metadata"]["antnav"]["robot"] == "r1"
    assert info["scan"]["complete"] is False and info["scan"]["lost_bytes"] > 0


def test_peek_header_and_schema_choice():
    assert peek_header(scan(3, 42)) == ("Scan", 42)
    assert peek_header(b"\xc1") == (None, None)
    assert peek_header(b"\x93\x01\x02\x03") == (None, None)  # a list, not a map
    assert schema_for("antnav/r/scan", "Scan") == "antnav.Scan"
    assert schema_for("antnav/r/scan", "Odometry") == UNKNOWN_SCHEMA  # type other than the topic's
    assert schema_for("antnav/r/sim/lidar", "Scan") == "antnav.Scan"  # topic not a known name: the tag decides
    assert schema_for("antnav/r/x", "Nope") == UNKNOWN_SCHEMA
    assert schema_for("antnav/r/x", None) == UNKNOWN_SCHEMA


def test_split_by_size(tmp_path):
    rng = np.random.default_rng(0)
    base = str(tmp_path / "big.mcap")
    limit = 64 * 1024
    n = 300
    with RecordingWriter(WriterOptions(base, split_size_bytes=limit), metadata={"robot": "r"}) as w:
        for i in range(n):
            w.write("antnav/r/scan", scan(i, T0 + i, rng.random(720, dtype=np.float32) * 8), T0 + i * MS)
    paths = w.paths
    assert paths == [split_path(base, k) for k in range(len(paths))]
    assert paths[0] == base and paths[1].endswith("big.1.mcap") and paths[2].endswith("big.2.mcap")
    # 300 scans of ~3.1 KB of random ranges (zstd barely shrinks them): about 14 files of 64 KB
    assert 10 <= len(paths) <= 18
    seqs = []
    for k, p in enumerate(paths):
        size = os.path.getsize(p)
        # at most one chunk (limit / 8) and one message past the limit, plus the summary section
        assert size <= limit + limit // 8 + 4096 + 8 * 1024, (p, size)
        if k < len(paths) - 1:
            assert size >= limit * 0.8, (p, size)
        with open(p, "rb") as fh:
            meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
        assert meta["antnav"]["part"] == str(k)
        seqs += [Scan.decode(m.data).seq for _, _, m in read_all(p)]
    assert seqs == list(range(n))


def test_split_by_duration(tmp_path):
    base = str(tmp_path / "dur.mcap")
    with RecordingWriter(WriterOptions(base, split_duration_s=2.5)) as w:
        for k in range(100):  # 10 Hz for 10 s
            w.write("antnav/r/odom", odom(T0 + k * 100 * MS), T0 + k * 100 * MS)
    assert len(w.paths) == 4
    for idx, p in enumerate(w.paths):
        msgs = read_all(p)
        times = [m.log_time for _, _, m in msgs]
        # file idx holds exactly [2.5 idx, 2.5 (idx + 1)) s
        assert times == [T0 + k * 100 * MS for k in range(25 * idx, 25 * idx + 25)]
        # sequence numbers continue across the parts of one recording
        assert [m.sequence for _, _, m in msgs] == list(range(25 * idx + 1, 25 * idx + 26))


def test_writer_options_are_validated(tmp_path):
    with pytest.raises(ValueError, match="split_size_bytes"):
        WriterOptions(str(tmp_path / "a.mcap"), split_size_bytes=10)
    with pytest.raises(ValueError, match="split_duration_s"):
        WriterOptions(str(tmp_path / "a.mcap"), split_duration_s=0)
    with pytest.raises(ValueError, match="compression"):
        WriterOptions(str(tmp_path / "a.mcap"), compression="gzip")
    with pytest.raises(ValueError, match="path"):
        WriterOptions("")
