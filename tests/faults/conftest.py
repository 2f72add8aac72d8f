"""Fixtures of the fault suite: one recording and its damaged copies."""
from __future__ import annotations

from pathlib import Path

import pytest

from antnav.services.runtime.mcapfile import iter_messages, read_metadata
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "recordings" / "default-realtime.mcap"


@pytest.fixture(scope="session")
def files(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("damaged")
    src = folder / "source.mcap"
    meta = read_metadata(str(CLIP))["antnav"]
    with RecordingWriter(WriterOptions(str(src)), metadata=meta) as w:
        for ch, m in iter_messages(str(CLIP)):
            w.write(ch.topic, m.data, m.log_time)
    data = src.read_bytes()
    out = {"missing": str(folder / "missing.mcap"), "folder": str(folder / "a-folder.mcap")}
    (folder / "a-folder.mcap").mkdir()
    flipped = bytearray(data)
    for k in range(8):
        flipped[len(data) // 4 + k * len(data) // 20] ^= 0x5A
    damaged_meta = bytearray(data)
    at = damaged_meta.index(b"services:")  # the profile text in the metadata record
    damaged_meta[at + 3] = 0xFF
    contents = {"empty": b"", "text": b"this is not a recording\n", "magic_cut": data[:5],
                "truncated": data[: int(len(data) * 0.6)], "flipped": bytes(flipped), "metadata": bytes(damaged_meta)}
    for name, body in contents.items():
        (folder / f"{name}.mcap").write_bytes(body)
        out[name] = str(folder / f"{name}.mcap")
    return out
