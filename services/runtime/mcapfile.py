"""Reading MCAP files that may be incomplete: the summary when there is one, else a careful scan.

A recorder that was killed leaves a file without a summary (DESIGN.md, known traps): the
seeking reader fails on it. `scan_records` walks the data section record by record, checks
that each record is complete, decompresses each chunk and checks its CRC, and stops at the
first record that is cut short or damaged, saying where and why in a `ScanReport`.
`info`, `recover` and `replay` all read through this module.
"""
from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from typing import Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (Attachment, Channel, Chunk, Footer, Header, McapRecord, Message, MessageIndex,
                          Metadata, Schema)
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_RECORD_HEADER = struct.Struct("<BQ")
# Records of the data section that carry content; indexes and the summary can be rebuilt.
_CONTENT = (Header, Schema, Channel, Message, Metadata, Attachment)


class McapFileError(ValueError):
    """The file is not MCAP at all (missing or wrong magic), or cannot be opened."""


@dataclass
class ScanReport:
    """What a scan found. `good_bytes` is the offset just past the last complete record kept."""

    path: str
    size: int = 0
    good_bytes: int = 0
    chunks: int = 0
    records: int = 0
    messages: int = 0
    complete: bool = False  # the footer and closing magic were reached
    stop_reason: str = ""   # why the scan stopped early ("" when complete)
    compression: dict[str, int] = field(default_factory=dict)  # chunks per compression name
    compressed_bytes: int = 0
    uncompressed_bytes: int = 0

    @property
    def lost_bytes(self) -> int:
        return max(0, self.size - self.good_bytes)


def _open(path: str):
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise McapFileError(f"cannot open {path!r}: {exc.strerror}") from None
    magic = fh.read(len(MAGIC))
    if magic != MAGIC:
        fh.close()
        raise McapFileError(f"{path!r} is not an MCAP file (bad or missing magic)")
    return fh


def _parse_one(raw: bytes) -> McapRecord | None:
    """One complete top-level record (header included) -> the mcap record object."""
    reader = StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=True, record_size_limit=None)
    for record in reader.records:
        return record
    return None


def scan_records(path: str, report: ScanReport | None = None) -> Iterator[McapRecord]:
    """Yield the content records (Header, Schema, Channel, Message, Metadata, Attachment) of every
    complete record in file order, the records of each intact chunk in their chunk order.

    Stops without raising at the first record that is cut short, fails to parse, or whose chunk
    does not decompress or fails its CRC; `report` says where. Raises McapFileError only for a
    file that is not MCAP.
    """
    report = report if report is not None else ScanReport(path)
    report.path = path
    report.size = os.path.getsize(path) if os.path.exists(path) else 0
    fh = _open(path)
    try:
        pos = len(MAGIC)
        report.good_bytes = pos
        while True:
            head = fh.read(_RECORD_HEADER.size)
            if len(head) == 0:
                report.stop_reason = f"the file ends at byte {pos} without a footer (the writer did not finish)"
                return
            if len(head) < _RECORD_HEADER.size:
                report.stop_reason = f"record header cut short at byte {pos}"
                return
            opcode, length = _RECORD_HEADER.unpack(head)
            if pos + _RECORD_HEADER.size + length > report.size:
                name = _opcode_name(opcode)
                report.stop_reason = (f"{name} record at byte {pos} is cut short: it needs {length} bytes, "
                                      f"{report.size - pos - _RECORD_HEADER.size} remain")
                return
            body = fh.read(length)
            try:
                record = _parse_one(head + body)
                inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else None
            except Exception as exc:  # any parse, decompression or CRC failure ends the good part
                report.stop_reason = f"{_opcode_name(opcode)} record at byte {pos} is damaged: {exc}"
                return
            pos += _RECORD_HEADER.size + length
            if isinstance(record, Footer):
                tail = fh.read(len(MAGIC))
                if tail != MAGIC:
                    report.stop_reason = f"footer at byte {pos - length - 9} is not followed by the closing magic"
                    return
                report.good_bytes = pos + len(MAGIC)
                report.complete = True
                return
            report.good_bytes = pos
            report.records += 1
            if inner is not None:
                report.chunks += 1
                name = record.compression or "none"
                report.compression[name] = report.compression.get(name, 0) + 1
                report.compressed_bytes += len(record.data)
                report.uncompressed_bytes += record.uncompressed_size
                for rec in inner:
                    if isinstance(rec, Message):
                        report.messages += 1
                    yield rec
            elif isinstance(record, _CONTENT):
                if isinstance(record, Message):
                    report.messages += 1
                yield record
            # DataEnd, indexes, statistics and summary offsets carry nothing a rewrite needs.
    finally:
        fh.close()


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def read_summary(path: str) -> Summary | None:
    """The summary section, or None when the file has none (a writer that did not finish)."""
    fh = _open(path)
    try:
        fh.seek(0)
        try:
            summary = SeekingReader(fh).get_summary()
        except Exception:
            return None  # no footer where one should be: unfinished file
        if summary is None or summary.statistics is None:
            return None
        return summary
    finally:
        fh.close()


def read_metadata(path: str, summary: Summary | None) -> dict[str, dict[str, str]]:
    """Metadata records by name (the last one wins when a name repeats)."""
    out: dict[str, dict[str, str]] = {}
    if summary is not None:
        fh = _open(path)
        try:
            fh.seek(0)
            for rec in SeekingReader(fh).iter_metadata():
                out[rec.name] = dict(rec.metadata)
        finally:
            fh.close()
        return out
    for rec in scan_records(path):
        if isinstance(rec, Metadata):
            out[rec.name] = dict(rec.metadata)
    return out


def channel_times(path: str, summary: Summary) -> dict[int, tuple[int, int, int]] | None:
    """channel id -> (count, first log time, last log time) from the message indexes, without
    decompressing any chunk; None when the file has no message indexes."""
    out: dict[int, list[int]] = {}
    fh = _open(path)
    try:
        for ci in summary.chunk_indexes:
            if not ci.message_index_offsets:
                return None
            for cid, offset in ci.message_index_offsets.items():
                fh.seek(offset)
                head = fh.read(_RECORD_HEADER.size)
                opcode, length = _RECORD_HEADER.unpack(head)
                if opcode != Opcode.MESSAGE_INDEX:
                    return None
                index = MessageIndex.read(ReadDataStream(io.BytesIO(fh.read(length))))
                if not index.records:
                    continue
                times = [t for t, _ in index.records]
                entry = out.setdefault(cid, [0, min(times), max(times)])
                entry[0] += len(times)
                entry[1] = min(entry[1], min(times))
                entry[2] = max(entry[2], max(times))
    finally:
        fh.close()
    return {cid: (c, a, b) for cid, (c, a, b) in out.items()}


def iter_messages(path: str, topics: Iterable[str] | None = None,
                  report: ScanReport | None = None) -> Iterator[tuple[Channel, Message]]:
    """(channel, message) pairs: in log-time order from an indexed file; in file order (which for
    the recorder's files is receive order) from the complete chunks of a file without a summary."""
    wanted = None if topics is None else set(topics)
    summary = read_summary(path)
    if summary is not None:
        fh = _open(path)
        try:
            fh.seek(0)
            for _schema, channel, message in SeekingReader(fh).iter_messages(
                    topics=None if wanted is None else sorted(wanted), log_time_order=True):
                yield channel, message
        finally:
            fh.close()
        return
    channels: dict[int, Channel] = {}
    for rec in scan_records(path, report):
        if isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            channel = channels.get(rec.channel_id)
            if channel is None:
                continue  # a message whose channel record was lost: nothing to say where it goes
            if wanted is None or channel.topic in wanted:
                yield channel, rec
