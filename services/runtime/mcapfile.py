"""Reading MCAP recordings that may be unfinished, damaged, or split over several files.

Three things can be wrong with a recording, and each is handled here, so that every tool
(`info`, `recover`, `clip`, `plot`, `replay`, the `antnav sim` summary) reads the same way:

- **Unfinished**: a writer that was killed leaves no summary (DESIGN.md, known traps), so the
  seeking reader fails, and the last record may be cut short. `scan_records` walks the data
  section record by record and ends cleanly at the cut.
- **Damaged**: a flipped byte anywhere. Every record's shape is checked before it is parsed
  (lengths that add up, a known compression, strings that are text); a record that fails is
  skipped by scanning forward for the next position where a valid record begins (a record
  length is a u64 whose top bytes are zero, so false starts are rare and are checked anyway).
  A chunk whose data does not decompress or fails its CRC is salvaged: its data is
  decompressed as far as it goes and its records are parsed one by one, each message checked
  (a known channel, a log time inside the chunk's range), so one bad byte costs the records it
  touches, not the file. Everything skipped is counted in a `ScanReport`.
- **Split**: a recording may continue in further files, ``run.mcap``, ``run.1.mcap``,
  ``run.2.mcap`` ... (a restarted recorder, or a split by size or duration; `parts_of`).
  Readers given ``run.mcap`` read every part, in order, as one recording.

Readers also validate what they read: `iter_decoded` decodes each payload with the type its
topic carries in the contract (not the type tag the payload claims) and counts what does not
decode instead of passing it on.
"""
from __future__ import annotations

import io
import mmap
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Header, McapRecord, Message, MessageIndex, Metadata, Schema
from mcap.summary import Summary

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_RECORD_HEADER = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_COMPRESSIONS = ("", "zstd", "lz4")
# Where a resync may land: any record type of the data or summary section (opcode 0x01..0x0f)
# whose u64 length has its top four bytes zero (no record here is 4 GB).
_CANDIDATE = re.compile(rb"[\x01-\x0f].{4}\x00\x00\x00\x00", re.DOTALL)
# records of one fixed length (bytes after the record header), and what to call one
_FIXED_LENGTH = {Opcode.DATA_END: (4, "a data-end record"), Opcode.FOOTER: (20, "a footer"),
                 Opcode.SUMMARY_OFFSET: (17, "a summary offset")}
_KEEP_SKIPS = 100  # skipped regions described one by one in a report; the rest only counted


class McapFileError(ValueError):
    """The file cannot be read at all: missing, unreadable, or not MCAP (no magic)."""


@dataclass
class Skip:
    """A region of the file (or of a chunk's data) that did not parse and was stepped over."""

    offset: int
    length: int
    reason: str


@dataclass
class ScanReport:
    """What a scan of one file found.

    good_bytes: the offset just past the last record read. complete: the footer and closing
    magic were reached. stop_reason: why the scan ended early ("" when complete). skipped:
    damaged regions stepped over (offset, length, why), and their count and bytes.
    damaged_chunks: chunks whose data did not decompress or failed its CRC; salvaged: the
    messages taken out of them record by record. damaged_records: records kept with their
    damaged text replaced (a metadata record with a bad byte in a value).
    """

    path: str
    size: int = 0
    good_bytes: int = 0
    chunks: int = 0
    records: int = 0
    messages: int = 0
    complete: bool = False
    stop_reason: str = ""
    compression: dict[str, int] = field(default_factory=dict)  # chunks per compression name
    compressed_bytes: int = 0
    uncompressed_bytes: int = 0
    skipped: list[Skip] = field(default_factory=list)
    skipped_regions: int = 0
    skipped_bytes: int = 0
    damaged_chunks: int = 0
    salvaged: int = 0
    damaged_records: int = 0
    salvaging: bool = False  # while the scan yields the records of a damaged chunk

    @property
    def tail_bytes(self) -> int:
        """Bytes after the last record read that were not read (an unfinished or cut tail)."""
        return 0 if self.complete else max(0, self.size - self.good_bytes)

    @property
    def lost_bytes(self) -> int:
        return self.tail_bytes + self.skipped_bytes

    @property
    def damaged(self) -> bool:
        """Something in the file (not just an unfinished end) could not be read as written."""
        return bool(self.skipped_regions or self.damaged_chunks or self.damaged_records)

    def skip(self, offset: int, length: int, reason: str) -> None:
        self.skipped_regions += 1
        self.skipped_bytes += length
        if len(self.skipped) < _KEEP_SKIPS:
            self.skipped.append(Skip(offset, length, reason))

    def damage_text(self) -> str:
        """One line on what was damaged ("" when nothing was)."""
        if not self.damaged:
            return ""
        bits = []
        if self.skipped_regions:
            first = self.skipped[0]
            bits.append(f"{self.skipped_regions} damaged region(s), {self.skipped_bytes} bytes skipped "
                        f"(first at byte {first.offset}: {first.reason})")
        if self.damaged_chunks:
            bits.append(f"{self.damaged_chunks} damaged chunk(s), {self.salvaged} messages salvaged from them")
        if self.damaged_records:
            bits.append(f"{self.damaged_records} record(s) with damaged text kept")
        return "; ".join(bits)


class _Bad(Exception):
    """A record whose bytes do not have the shape its type needs."""


class _Cursor:
    """Bounds-checked little-endian reads from buf[pos:end]."""

    __slots__ = ("buf", "pos", "end", "lenient")

    def __init__(self, buf, pos: int, end: int, lenient: bool = False):
        self.buf, self.pos, self.end, self.lenient = buf, pos, end, lenient

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > self.end:
            raise _Bad("a length runs past the end of its record")
        out = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def text(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            if not self.lenient:
                raise _Bad("a string that is not UTF-8 text") from None
            raise _Damaged(raw.decode("utf-8", errors="replace")) from None

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        stop = self.pos + size
        if stop > self.end:
            raise _Bad("a map runs past the end of its record")
        out: dict[str, str] = {}
        damaged = False
        while self.pos < stop:
            key = self._lenient_text()
            value = self._lenient_text()
            damaged = damaged or isinstance(key, _Damaged) or isinstance(value, _Damaged)
            out[str(key)] = str(value)
        if self.pos != stop:
            raise _Bad("a map's entries do not add up to its length")
        if damaged:
            raise _DamagedMap(out)
        return out

    def _lenient_text(self):
        try:
            return self.text()
        except _Damaged as exc:
            return exc

    def done(self) -> None:
        if self.pos != self.end:
            raise _Bad("the fields do not add up to the record's length")


class _Damaged(Exception):
    """Text with invalid UTF-8, decoded with replacement characters (lenient cursors only)."""

    def __str__(self) -> str:
        return str(self.args[0])


class _DamagedMap(Exception):
    """A metadata map with damaged text; args[0] is the map with replacement characters."""


def _parse(op: int, buf, start: int, end: int, lenient: bool = False) -> McapRecord | None:
    """The record of opcode `op` whose body is buf[start:end], every field checked; None for
    the record types that carry nothing a reader needs (indexes, statistics). Raises _Bad."""
    c = _Cursor(buf, start, end, lenient)
    if op == Opcode.MESSAGE:
        if end - start < _MESSAGE_HEAD.size:
            raise _Bad("a message record shorter than its header")
        cid, seq, log_time, pub_time = _MESSAGE_HEAD.unpack(c.take(_MESSAGE_HEAD.size))
        return Message(channel_id=cid, sequence=seq, log_time=log_time, publish_time=pub_time,
                       data=c.take(end - c.pos))
    if op == Opcode.CHUNK:
        t0, t1, usize, crc = c.u64(), c.u64(), c.u64(), c.u32()
        compression = c.text()
        if compression not in _COMPRESSIONS:
            raise _Bad(f"unknown chunk compression {compression[:16]!r}")
        data = c.take(c.u64())
        c.done()
        if t1 < t0:
            raise _Bad("a chunk that ends before it starts")
        return Chunk(compression=compression, data=data, message_start_time=t0, message_end_time=t1,
                     uncompressed_crc=crc, uncompressed_size=usize)
    if op == Opcode.CHANNEL:
        cid, sid, topic, enc = c.u16(), c.u16(), c.text(), c.text()
        meta = c.string_map()
        c.done()
        return Channel(id=cid, schema_id=sid, topic=topic, message_encoding=enc, metadata=meta)
    if op == Opcode.SCHEMA:
        sid, name, enc = c.u16(), c.text(), c.text()
        data = c.take(c.u32())
        c.done()
        return Schema(id=sid, name=name, encoding=enc, data=data)
    if op == Opcode.METADATA:
        name = c.text()
        meta = c.string_map()
        c.done()
        return Metadata(name=name, metadata=meta)
    if op == Opcode.HEADER:
        profile, library = c.text(), c.text()
        c.done()
        return Header(profile=profile, library=library)
    if op == Opcode.ATTACHMENT:
        log_time, create_time, name, media = c.u64(), c.u64(), c.text(), c.text()
        data = c.take(c.u64())
        c.u32()
        c.done()
        return Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media, data=data)
    if op == Opcode.MESSAGE_INDEX:
        c.u16()
        size = c.u32()
        if size % 16 or c.pos + size != end:
            raise _Bad("a message index whose entries do not add up")
        return None
    if op in _FIXED_LENGTH:
        length, what = _FIXED_LENGTH[op]
        if end - start != length:
            raise _Bad(f"{what} of the wrong length")
        return None
    if op in (Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.STATISTICS, Opcode.METADATA_INDEX):
        return None  # summary records: rebuilt by any writer, never needed to read the data
    raise _Bad(f"unknown record type 0x{op:02x}")


def _parse_lenient(op: int, buf, start: int, end: int) -> tuple[McapRecord | None, bool]:
    """As _parse; a metadata record with bad text is kept with replacement characters
    (second value True). Channels and schemas with bad text are refused: a wrong topic or
    schema name would file messages under a name they never had."""
    try:
        return _parse(op, buf, start, end, lenient=op == Opcode.METADATA), False
    except (_Damaged, _DamagedMap):
        c = _Cursor(buf, start, end, lenient=True)
        try:
            name = c.text()
        except _Damaged as exc:
            name = str(exc)
        try:
            meta = c.string_map()
        except _DamagedMap as exc:
            meta = exc.args[0]
        return Metadata(name=name, metadata=meta), True


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def _open(path: str):
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise McapFileError(f"cannot open {path!r}: {exc.strerror}") from None
    try:
        magic = fh.read(len(MAGIC))
    except OSError as exc:  # a folder, or a device that cannot be read
        fh.close()
        raise McapFileError(f"cannot read {path!r}: {exc.strerror}") from None
    if magic != MAGIC:
        fh.close()
        raise McapFileError(f"{path!r} is not an MCAP file (bad or missing magic)")
    return fh


def _map(fh):
    return mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)


# --------------------------------------------------------------------------- chunks
def _decompress_partial(chunk: Chunk) -> bytes:
    """As much of a chunk's data as decompresses, fed in small pieces so that a corruption
    keeps the output produced before it."""
    if chunk.compression == "":
        return chunk.data
    if chunk.compression == "zstd":
        import zstandard

        dec = zstandard.ZstdDecompressor().decompressobj()
        error = zstandard.ZstdError
    else:
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
        error = RuntimeError
    out = bytearray()
    data = chunk.data
    for i in range(0, len(data), 1024):
        try:
            out += dec.decompress(data[i:i + 1024])
        except (error, ValueError, EOFError):
            break
    return bytes(out)


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    return chunk.data


def _chunk_records(chunk: Chunk, channels: set[int], report: ScanReport, offset: int) -> list[McapRecord]:
    """The records of one chunk; a damaged one is salvaged record by record."""
    try:
        data = _decompress(chunk)
        intact = chunk.uncompressed_crc == 0 or zlib.crc32(data) == chunk.uncompressed_crc
    except Exception:  # any decompression failure: salvage below
        data, intact = b"", False
    if not intact:
        data = _decompress_partial(chunk)
        intact = bool(chunk.uncompressed_crc) and zlib.crc32(data) == chunk.uncompressed_crc
    # A damaged chunk's messages must name a known channel and lie in the chunk's time range,
    # else the bytes are taken for damage and stepped over one at a time.
    check_times = not intact
    out: list[McapRecord] = []
    pos, n = 0, len(data)
    skip_from = None
    t0, t1 = chunk.message_start_time, chunk.message_end_time
    while pos + 9 <= n:
        op, length = _RECORD_HEADER.unpack_from(data, pos)
        end = pos + 9 + length
        rec = None
        if op == Opcode.MESSAGE and end <= n and length >= _MESSAGE_HEAD.size:  # (most records: inline)
            cid, seq, log_time, pub_time = _MESSAGE_HEAD.unpack_from(data, pos + 9)
            if not check_times or (cid in channels and t0 <= log_time <= t1):
                rec = Message(channel_id=cid, sequence=seq, log_time=log_time, publish_time=pub_time,
                              data=data[pos + 9 + _MESSAGE_HEAD.size:end])
        elif end <= n and op in (Opcode.CHANNEL, Opcode.SCHEMA):
            try:
                rec = _parse(op, data, pos + 9, end)
            except _Bad:
                rec = None
        elif end <= n and intact:
            pos = end  # a record type that chunks may hold but readers do not need
            continue
        if rec is None:
            if skip_from is None:
                skip_from = pos
            pos += 1
            continue
        if skip_from is not None:
            report.skip(offset, pos - skip_from, f"damaged records inside the chunk at byte {offset}")
            skip_from = None
        if isinstance(rec, Channel):
            channels.add(rec.id)
        out.append(rec)
        pos = end
    if skip_from is not None or pos < n:
        start = skip_from if skip_from is not None else pos
        report.skip(offset, n - start, f"damaged end of the chunk at byte {offset}")
    if not intact:
        report.damaged_chunks += 1
        report.salvaged += sum(1 for r in out if isinstance(r, Message))
    return out


# --------------------------------------------------------------------------- the scan
def _next_record(buf, start: int, end: int) -> int | None:
    """The first offset >= start where a record of valid shape begins, or None."""
    for m in _CANDIDATE.finditer(buf, start, end):
        pos = m.start()
        op, length = _RECORD_HEADER.unpack_from(buf, pos)
        stop = pos + 9 + length
        if stop > end:
            continue
        try:
            _parse(op, buf, pos + 9, stop)
        except Exception:  # _Bad, or text that is not UTF-8 in a candidate that is no record
            continue
        return pos
    return None


def _summary_records(buf, size: int) -> list[McapRecord]:
    """Schemas and channels of the summary section, if the footer is intact (used to place
    messages whose channel record was lost in the data section)."""
    foot = size - len(MAGIC) - 9 - 20
    if foot < len(MAGIC) or bytes(buf[size - len(MAGIC):size]) != MAGIC:
        return []
    op, length = _RECORD_HEADER.unpack_from(buf, foot)
    if op != Opcode.FOOTER or length != 20:
        return []
    summary_start = _U64.unpack_from(buf, foot + 9)[0]
    if not len(MAGIC) < summary_start < foot:
        return []
    out, pos = [], summary_start
    while pos + 9 <= foot:
        op, length = _RECORD_HEADER.unpack_from(buf, pos)
        stop = pos + 9 + length
        if stop > foot:
            break
        if op in (Opcode.SCHEMA, Opcode.CHANNEL):
            try:
                out.append(_parse(op, buf, pos + 9, stop))
            except _Bad:
                pass
        pos = stop
    return out


def scan_records(path: str, report: ScanReport | None = None, chunks: bool = True) -> Iterator[McapRecord]:
    """Yield the content records (Header, Schema, Channel, Message, Metadata, Attachment) of
    one file in file order, the records of each chunk in their chunk order, the schemas and
    channels of an intact summary first. With chunks=False, chunks are stepped over without
    being decompressed (for what lies outside them: metadata, attachments).

    Damage is stepped over (see the module's docstring) and counted in `report`; the scan ends
    at the footer, at the end of the file, or at a last record that is cut short. Raises
    McapFileError only for a file that cannot be read at all.
    """
    report = report if report is not None else ScanReport(path)
    report.path = path
    fh = _open(path)
    try:
        size = os.fstat(fh.fileno()).st_size
        report.size = size
        report.good_bytes = len(MAGIC)
        if size <= len(MAGIC):
            report.stop_reason = f"the file ends at byte {size}, right after the magic"
            return
        buf = _map(fh)
        try:
            yield from _scan(buf, size, report, chunks)
        finally:
            buf.close()
    finally:
        fh.close()


def _scan(buf, size: int, report: ScanReport, chunks: bool = True) -> Iterator[McapRecord]:
    channels: set[int] = set()
    for rec in _summary_records(buf, size):
        if isinstance(rec, Channel):
            channels.add(rec.id)
        yield rec
    pos = len(MAGIC)
    while True:
        if pos >= size:
            report.stop_reason = f"the file ends at byte {pos} without a footer (the writer did not finish)"
            return
        if pos + 9 > size:
            report.stop_reason = f"record header cut short at byte {pos}"
            return
        op, length = _RECORD_HEADER.unpack_from(buf, pos)
        stop = pos + 9 + length
        rec, problem, damaged_text = None, "", False
        if stop > size:
            problem = (f"{_opcode_name(op)} record at byte {pos} is cut short: it needs {length} bytes, "
                       f"{size - pos - 9} remain")
        else:
            try:
                rec, damaged_text = _parse_lenient(op, buf, pos + 9, stop)
            except _Bad as exc:
                problem = f"{_opcode_name(op)} record at byte {pos} is damaged: {exc}"
        if problem:
            nxt = _next_record(buf, pos + 1, size)
            if nxt is None:  # nothing valid after it: an unfinished (cut) or damaged tail
                report.stop_reason = problem
                return
            report.skip(pos, nxt - pos, problem)
            pos = nxt
            continue
        pos = stop
        report.good_bytes = pos
        if op == Opcode.FOOTER:
            if bytes(buf[pos:pos + len(MAGIC)]) != MAGIC:
                report.stop_reason = f"footer at byte {pos - 29} is not followed by the closing magic"
                return
            report.good_bytes = pos + len(MAGIC)
            report.complete = True
            return
        report.records += 1
        report.damaged_records += damaged_text
        if isinstance(rec, Chunk):
            report.chunks += 1
            name = rec.compression or "none"
            report.compression[name] = report.compression.get(name, 0) + 1
            report.compressed_bytes += len(rec.data)
            report.uncompressed_bytes += rec.uncompressed_size
            if not chunks:
                continue
            damaged_before = report.damaged_chunks
            inner_records = _chunk_records(rec, channels, report, pos - 9 - length)
            report.salvaging = report.damaged_chunks > damaged_before
            for inner in inner_records:
                if isinstance(inner, Message):
                    report.messages += 1
                yield inner
            report.salvaging = False
        elif rec is not None:
            if isinstance(rec, Message):
                report.messages += 1
            elif isinstance(rec, Channel):
                channels.add(rec.id)
            yield rec


# --------------------------------------------------------------------------- split recordings
def split_path(path: str, index: int) -> str:
    """The file of part `index` of a recording: part 0 is `path` itself (run.mcap), part k >= 1
    is run.k.mcap beside it."""
    if index == 0:
        return path
    stem, suffix = os.path.splitext(path)
    return f"{stem}.{index}{suffix or '.mcap'}"


def parts_of(path: str) -> list[str]:
    """The files of the recording `path`: the file itself and run.1.mcap, run.2.mcap ... as long
    as they follow without a gap. A missing `path` is kept (readers then say so)."""
    parts = [path]
    index = 1
    while os.path.isfile(split_path(path, index)):
        parts.append(split_path(path, index))
        index += 1
    return parts


# --------------------------------------------------------------------------- summaries
def read_summary(path: str) -> Summary | None:
    """The summary section of one file, or None when it has none (a writer that did not
    finish) or it cannot be read."""
    fh = _open(path)
    try:
        fh.seek(0)
        try:
            summary = SeekingReader(fh).get_summary()
        except Exception:
            return None  # no footer where one should be: unfinished (or damaged) file
        if summary is None or summary.statistics is None:
            return None
        return summary
    finally:
        fh.close()


def read_metadata(path: str, summary: Summary | None = None, stats: "ReadStats | None" = None
                  ) -> dict[str, dict[str, str]]:
    """Metadata records by name over every part of a recording (the first one of a name wins:
    the first part describes how the recording was made). A record whose text is damaged is kept
    with replacement characters, and said in `stats`."""
    out: dict[str, dict[str, str]] = {}
    for part in parts_of(path):
        report = ScanReport(part)
        for rec in scan_records(part, report, chunks=False):
            if isinstance(rec, Metadata) and rec.name not in out:
                out[rec.name] = dict(rec.metadata)
        if stats is not None and report.damaged_records:
            stats.reports.append(report)
    return out


def channel_times(path: str, summary: Summary) -> dict[int, tuple[int, int, int]] | None:
    """channel id -> (count, first log time, last log time) from the message indexes, without
    decompressing any chunk; None when the file has no (readable) message indexes."""
    out: dict[int, list[int]] = {}
    fh = _open(path)
    try:
        for ci in summary.chunk_indexes:
            if not ci.message_index_offsets:
                return None
            for cid, offset in ci.message_index_offsets.items():
                fh.seek(offset)
                head = fh.read(_RECORD_HEADER.size)
                if len(head) < _RECORD_HEADER.size:
                    return None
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


# --------------------------------------------------------------------------- messages
@dataclass
class ReadStats:
    """What reading a recording met: its parts, a scan report for every part that was read by
    scanning (unindexed or damaged), and the payloads that did not decode, per topic and kind."""

    parts: list[str] = field(default_factory=list)
    reports: list[ScanReport] = field(default_factory=list)
    undecodable: dict[str, int] = field(default_factory=dict)  # "topic: kind" -> count

    @property
    def damaged(self) -> bool:
        return any(r.damaged for r in self.reports)

    @property
    def unfinished(self) -> list[str]:
        return [r.path for r in self.reports if not r.complete]

    def problem_line(self) -> str:
        """One line on what was wrong with the recording ("" when nothing was): damage, payloads
        that do not decode, parts that are unfinished (their writer was killed)."""
        bits = [f"{r.path} is damaged: {r.damage_text()}" for r in self.reports if r.damaged]
        unfinished = [r for r in self.reports if not r.complete and not r.damaged]
        if unfinished:
            bits.append(f"{unfinished[0].path} is unfinished ({len(unfinished)} part(s) without a summary, read "
                        f"up to where they end: {unfinished[0].stop_reason}; `antnav recover` writes an indexed copy)")
        if self.undecodable:
            total = sum(self.undecodable.values())
            worst = max(self.undecodable, key=self.undecodable.get)
            bits.append(f"{total} payload(s) that do not decode with the contract skipped "
                        f"({len(self.undecodable)} topic/kind pair(s); most: {worst} x{self.undecodable[worst]})")
        return "; ".join(bits)


def _iter_one(path: str, wanted: set[str] | None, stats: ReadStats) -> Iterator[tuple[Channel, Message]]:
    summary = read_summary(path)
    # what the index gave before a damaged chunk stopped it: everything before `last` (it reads in
    # log-time order, and opens a chunk only when its first time comes), and these at `last`
    last, at_last = None, set()
    if summary is not None:
        fh = _open(path)
        try:
            fh.seek(0)
            try:
                for _schema, channel, message in SeekingReader(fh, validate_crcs=True).iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True):
                    if message.log_time != last:
                        last, at_last = message.log_time, set()
                    at_last.add((channel.topic, message.sequence))
                    yield channel, message
                return
            except Exception:  # a damaged chunk behind an intact index: read the rest by scanning
                pass
        finally:
            fh.close()
    report = ScanReport(path)
    stats.reports.append(report)
    channels: dict[int, Channel] = {}
    for rec in scan_records(path, report):
        if isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Message):
            channel = channels.get(rec.channel_id)
            if channel is None:
                continue  # a message whose channel record was lost: nothing to say where it goes
            if wanted is not None and channel.topic not in wanted:
                continue
            if last is not None and (rec.log_time < last or (rec.log_time == last
                                                              and (channel.topic, rec.sequence) in at_last)):
                continue  # given by the index already
            yield channel, rec


def iter_messages(path: str, topics: Iterable[str] | None = None, stats: ReadStats | None = None,
                  single: bool = False) -> Iterator[tuple[Channel, Message]]:
    """(channel, message) pairs of every part of the recording `path` (only the file itself with
    single=True), part after part: in log-time order from an indexed, intact file; in file order
    (which for the recorder's files is receive order) from the readable records of an unfinished
    or damaged one."""
    wanted = None if topics is None else set(topics)
    stats = stats if stats is not None else ReadStats()
    stats.parts = [path] if single else parts_of(path)
    for part in stats.parts:
        yield from _iter_one(part, wanted, stats)


def expected_type(key: str):
    """The message type the contract puts on a key (antnav/<robot>/<topic>): the topic's own
    (sim/state -> SimState), else the type of its last part (sim/scan -> Scan); None for a
    topic the contract does not name."""
    from antnav.messages import BY_TOPIC

    parts = str(key).split("/", 2)
    topic = parts[2] if len(parts) == 3 else str(key)
    return BY_TOPIC.get(topic) or BY_TOPIC.get(topic.rsplit("/", 1)[-1])


def decode_recorded(key: str, data: bytes, counts: dict[str, int] | None = None):
    """The message of a recorded payload, decoded as the type its key carries (a payload of any
    other type there is refused, whatever its tag says); None if it does not decode, counted in
    `counts` under "topic: kind". Topics outside the contract decode by their tag."""
    from antnav.messages import decode_any

    cls = expected_type(key)
    try:
        return cls.decode(data) if cls is not None else decode_any(data)
    except Exception as exc:  # MessageError, or anything a decoder lets through: never trusted
        if counts is not None:
            topic = str(key).split("/", 2)[-1]
            label = f"{topic}: {getattr(exc, 'kind', type(exc).__name__)}"
            counts[label] = counts.get(label, 0) + 1
        return None


def iter_decoded(path: str, robot: str | None = None, topics: Iterable[str] | None = None,
                 stats: ReadStats | None = None,
                 keep: Callable[[str], bool] | None = None) -> Iterator[tuple[str, int, object]]:
    """(topic, log time, message) of every payload under antnav/<robot>/ (any robot when None)
    that decodes with the contract; the rest is counted in `stats.undecodable`. `topics`
    (topic names after the robot, e.g. "scan", "sim/state") or `keep(topic)` select."""
    stats = stats if stats is not None else ReadStats()
    wanted = None if topics is None else set(topics)
    for channel, message in iter_messages(path, stats=stats):
        parts = channel.topic.split("/", 2)
        if len(parts) < 3 or parts[0] != "antnav" or (robot is not None and parts[1] != robot):
            continue
        topic = parts[2]
        if (wanted is not None and topic not in wanted) or (keep is not None and not keep(topic)):
            continue
        msg = decode_recorded(channel.topic, message.data, stats.undecodable)
        if msg is not None:
            yield topic, message.log_time, msg
