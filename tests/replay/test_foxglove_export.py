"""`antnav export foxglove` of the golden clips, and of a recording whose writer was killed."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from antnav.foxglove.export import export_foxglove
from antnav.services.runtime.mcapfile import read_summary
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions
from antnav.tools.recover import recover
from tests.foxglove_util import compare_export, read_mcap

CLIPS = sorted((Path(__file__).resolve().parents[2] / "recordings").glob("*.mcap"))


def antnav(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "antnav.cli", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def raw_messages(path: str) -> list[tuple]:
    return [(c.topic, m.log_time, m.publish_time, m.data) for _s, c, m in read_mcap(path)
            if c.message_encoding == "msgpack"]


@pytest.mark.parametrize("clip", CLIPS, ids=lambda p: p.stem)
def test_golden_clip_exports_and_reads_back_field_by_field(clip, tmp_path):
    out = tmp_path / "out.mcap"
    res = antnav("export", "foxglove", str(clip), str(out))
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""  # a complete clip: nothing to warn about
    assert res.stdout.startswith(f"exported {out}")
    assert read_summary(str(out)) is not None  # indexed, with a summary
    counts = compare_export(str(clip), str(out))
    assert counts["/scan"] > 0 and counts["/grid"] > 0 and counts["/path"] > 0 and counts["/tf"] > 0
    # no raw channel unless asked for
    assert raw_messages(str(out)) == []


def test_keep_raw_copies_the_original_channels_byte_for_byte(tmp_path):
    clip = CLIPS[0]
    out = tmp_path / "out.mcap"
    result = export_foxglove(str(clip), str(out), keep_raw=True)
    assert sorted(raw_messages(str(out))) == sorted(raw_messages(str(clip)))
    assert result.raw == len(raw_messages(str(clip)))
    with open(out, "rb") as fh:
        reader = make_reader(fh)
        names = {s.name for s in reader.get_summary().schemas.values()}
        metadata = {m.name for m in reader.iter_metadata()}
    assert {"antnav.Scan", "foxglove.LaserScan"} <= names
    assert {"antnav", "antnav.export"} <= metadata  # the recording's own metadata is kept


def killed_recording(clip: Path, path: Path) -> list:
    """The clip's traffic written again as the recorder does, with small chunks, then cut in the middle
    of a chunk as a killed writer leaves it; returns the messages written."""
    msgs = read_mcap(str(clip))
    with RecordingWriter(WriterOptions(str(path), chunk_size=16 * 1024)) as writer:
        for _s, channel, message in msgs:
            writer.write(channel.topic, message.data, message.log_time)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    return msgs


def test_a_truncated_recording_exports_what_recover_keeps_and_says_so(tmp_path):
    cut = tmp_path / "killed.mcap"
    written = killed_recording(CLIPS[0], cut)
    recovered = tmp_path / "recovered.mcap"
    kept = recover(str(cut), str(recovered))
    assert 0 < kept.messages < len(written)

    out = tmp_path / "out.mcap"
    res = antnav("export", "foxglove", str(cut), str(out), "--keep-raw")
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "is incomplete" in lines[0]
    assert f"exported the {kept.messages} messages that `antnav recover` keeps" in lines[0]
    # the very messages recover keeps, with their times, and each one's Foxglove form
    assert sorted(raw_messages(str(out))) == sorted(raw_messages(str(recovered)))
    counts = compare_export(str(recovered), str(out))
    assert sum(v for k, v in counts.items() if k.startswith("/antnav/")) == kept.messages


def test_command_line_errors_are_one_line(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("not a recording")
    for args in (["export", "parquet", "a", "b"], ["export", "foxglove", str(bad), str(tmp_path / "o.mcap")],
                 ["export", "foxglove", str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")],
                 ["export", "foxglove", str(CLIPS[0]), str(CLIPS[0])],
                 ["export", "foxglove", str(CLIPS[0]), str(tmp_path / "o.mcap"), "--robot", "nobody"]):
        res = antnav(*args)
        assert res.returncode == 2, args
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "o.mcap").exists()
