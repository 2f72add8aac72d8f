"""`recover` on damaged recordings: ten random flipped bytes (20 seeds), a damaged metadata record.

The recording is a stack run's traffic as the recorder writes it: the golden clips' messages
(recordings/), repeated with shifted log times to the size of a 25 s run (~1 MB, ~5,600 messages),
through the recorder's writer. A kept message must be byte-identical to the original (topic, log
time, payload); at least 95 % of them are kept for every seed, the output is a valid indexed MCAP,
and the report says what was skipped.
"""
from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from antnav.services.runtime.mcapfile import iter_messages, read_summary
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions
from antnav.tools.info import describe
from antnav.tools.recover import recover

REPO = Path(__file__).resolve().parents[2]
CLIPS = sorted((REPO / "recordings").glob("*.mcap"))
KEEP_AT_LEAST = 0.95


def messages(path: str) -> set[tuple[str, int, bytes]]:
    with open(path, "rb") as fh:
        return {(c.topic, m.log_time, m.data) for _s, c, m in make_reader(fh).iter_messages(log_time_order=False)}


@pytest.fixture(scope="module")
def run_recording(tmp_path_factory) -> str:
    """A run-sized recording in the recorder's layout, from the stack's own traffic."""
    path = str(tmp_path_factory.mktemp("flips") / "run.mcap")
    traffic = [(ch.topic, m.data, m.log_time) for clip in CLIPS for ch, m in iter_messages(str(clip))]
    assert len(traffic) > 1000
    with RecordingWriter(WriterOptions(path), metadata={"robot": "sim", "profile": "robot: sim\n"}) as w:
        offset, last = 0, None
        while w.written < 5600:
            first = traffic[0][2]
            for topic, data, t in traffic:
                w.write(topic, data, t - first + offset + 1_000_000_000)
                last = t - first + offset
            offset = last + 10_000_000
    return path


@pytest.mark.parametrize("seed", range(20))
def test_ten_flipped_bytes_cost_at_most_five_percent(run_recording, tmp_path, seed):
    original = messages(run_recording)
    data = bytearray(Path(run_recording).read_bytes())
    rng = random.Random(seed)
    for _ in range(10):
        data[rng.randrange(8, len(data))] ^= rng.randrange(1, 256)
    bad, out = tmp_path / "bad.mcap", tmp_path / "out.mcap"
    bad.write_bytes(bytes(data))
    result = recover(str(bad), str(out))
    kept = messages(str(out))
    intact = len(kept & original) / len(original)
    print(f"seed {seed}: {intact:.4f} of {len(original)} messages kept intact; {result.report.damage_text()}")
    assert intact >= KEEP_AT_LEAST
    assert read_summary(str(out)) is not None and result.messages == len(kept)
    text = "\n".join(result.lines())
    if result.report.damaged:
        assert "skipped" in text or "salvaged" in text


def test_the_command_reports_damage_on_one_line_and_exit_code_1(run_recording, tmp_path):
    data = bytearray(Path(run_recording).read_bytes())
    data[len(data) // 3] ^= 0x5A
    data[len(data) // 2 + 7] ^= 0xA5
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    res = subprocess.run([sys.executable, "-m", "antnav.cli", "recover", str(bad), str(tmp_path / "out.mcap")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "damaged" in res.stderr and "Traceback" not in res.stderr
    assert "kept:" in res.stdout and ("skipped" in res.stdout or "salvaged" in res.stdout)


def test_a_damaged_metadata_record_costs_nothing_else(run_recording, tmp_path):
    data = bytearray(Path(run_recording).read_bytes())
    at = data.index(b"robot: sim")  # inside the metadata record's profile text
    data[at + 2] = 0xFF  # not UTF-8 any more
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    info = describe(str(bad))  # once a UnicodeDecodeError
    assert info["message_count"] == len(messages(run_recording))
    assert info["metadata"]["antnav"]["robot"] == "sim" and "damaged" in info["damage"]
    result = recover(str(bad), str(tmp_path / "out.mcap"))
    assert result.messages == len(messages(run_recording)) and result.metadata == 1
