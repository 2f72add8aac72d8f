"""Writing antnav traffic to MCAP: one channel per key expression, JSON Schemas, split files.

This module knows MCAP and the message contract but nothing of Zenoh or threads, so the
recorder service, the recover tool and the tests all write files the same way.

Layout of a file (docs/recording.md):
- one channel per key expression (the channel topic is the full key, e.g. ``antnav/r1/scan``),
  message encoding ``msgpack``, schema encoding ``jsonschema`` with the type's JSON Schema;
- a payload that is not a readable antnav message of the channel's type is still written, raw,
  on a second channel of the same topic whose schema is ``antnav.Unknown`` (and counted);
- log time = receive time (ns, wall clock), publish time = the message's ``stamp``
  (the log time when the payload has none), sequence = a per-channel counter from 1;
- a metadata record ``antnav`` at the start of every file, so it survives a killed writer;
- a recording split by size or duration (or continued by a restarted recorder) goes on in
  ``run.1.mcap``, ``run.2.mcap`` ... beside ``run.mcap`` (`antnav.services.runtime.mcapfile.parts_of`);
- zstd (or lz4) compressed chunks; ``flush()`` closes the chunk in progress and hands the
  bytes to the OS, so a killed process loses at most what arrived since the last flush.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Mapping

from mcap.writer import CompressionType, Writer

from antnav.messages import BY_NAME, BY_TOPIC, MessageError
from antnav.messages.codec import unpack

from .mcapfile import split_path

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
UNKNOWN_SCHEMA = "antnav.Unknown"
METADATA_NAME = "antnav"
PROFILE = "antnav"  # the MCAP header's profile field

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}

_UNKNOWN_SCHEMA_DATA = json.dumps({
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": UNKNOWN_SCHEMA,
    "description": "A payload that is not a readable antnav message of the channel's type "
                   "(no msgpack map, no or an unknown _type tag, or a type other than the topic's); "
                   "kept as the raw bytes that arrived.",
}).encode()


class RecordingError(RuntimeError):
    """The recording cannot be written (the output cannot be opened or written)."""


@dataclass(frozen=True)
class WriterOptions:
    """Where and how to write.

    path: the output file. With a split, the parts after it are ``<stem>.1<suffix>``, ``.2`` ...
    first_part: the index of the first part written (0: `path` itself; a restarted recorder
        continues a recording at its next free index).
    overwrite: replace a file that exists (False: refuse with RecordingError).
    split_size_bytes: start a new file once this many bytes are written (None: no split by size).
    split_duration_s: start a new file once a file spans this many seconds of log time (None: no split).
    compression: "zstd", "lz4" or "none" (per chunk).
    chunk_size: uncompressed bytes after which a chunk is closed even between flushes. Small
        chunks (16 KB) keep damage local: a flipped byte in a compressed chunk garbles the rest
        of that chunk, so with 16 KB chunks ten flipped bytes cost 0.2-1.4 % of a run's messages
        (`antnav recover`), where 1 MB chunks lost a fifth on average and up to 40 %; the price
        is files about a third larger than with 1 MB chunks. They also reach the disk sooner: a killed writer loses
        only the chunk in progress, not all since the last flush.
    """

    path: str
    split_size_bytes: int | None = None
    split_duration_s: float | None = None
    compression: str = "zstd"
    chunk_size: int = 16 * 1024
    first_part: int = 0
    overwrite: bool = True

    def __post_init__(self):
        if not isinstance(self.path, str) or not self.path:
            raise ValueError("path: an output file name is required")
        if self.split_size_bytes is not None and not (self.split_size_bytes >= 4096):
            raise ValueError(f"split_size_bytes: must be >= 4096 (4 KB), got {self.split_size_bytes}")
        if self.split_duration_s is not None and not (self.split_duration_s > 0):
            raise ValueError(f"split_duration_s: must be > 0, got {self.split_duration_s}")
        if self.compression not in _COMPRESSION:
            raise ValueError(f"compression: {self.compression!r} is not one of {', '.join(_COMPRESSION)}")
        if not (self.chunk_size >= 1024):
            raise ValueError(f"chunk_size: must be >= 1024 bytes, got {self.chunk_size}")
        if isinstance(self.first_part, bool) or not isinstance(self.first_part, int) or self.first_part < 0:
            raise ValueError(f"first_part: must be an integer >= 0, got {self.first_part!r}")

    @property
    def splitting(self) -> bool:
        return self.split_size_bytes is not None or self.split_duration_s is not None


def peek_header(payload: bytes) -> tuple[str | None, int | None]:
    """(`_type`, `stamp`) of a payload, or None for what it does not have.

    Unpacks the msgpack map without building or validating the message (about 2 us for a
    720-beam scan against 15 us for a full decode): the recorder keeps every payload as it
    arrived and leaves validation to the consumers.
    """
    try:
        wire = unpack(bytes(payload))
    except MessageError:
        return None, None
    if not isinstance(wire, dict):
        return None, None
    tag = wire.get("_type")
    stamp = wire.get("stamp")
    if not isinstance(tag, str):
        tag = None
    if isinstance(stamp, bool) or not isinstance(stamp, int) or stamp < 0:
        stamp = None
    return tag, stamp


def schema_for(key: str, type_name: str | None) -> str:
    """The schema name a payload of `type_name` on `key` is written under.

    The topic (last part of the key) names the expected type when it is a known topic;
    a payload of another type there, or of no known type, is recorded as antnav.Unknown.
    """
    expected = BY_TOPIC.get(key.rsplit("/", 1)[-1])
    if type_name is None or type_name not in BY_NAME:
        return UNKNOWN_SCHEMA
    if expected is not None and expected.TYPE != type_name:
        return UNKNOWN_SCHEMA
    return f"antnav.{type_name}"


@dataclass
class ChannelStats:
    topic: str
    schema: str
    count: int = 0
    first_log_ns: int = 0
    last_log_ns: int = 0


class RecordingWriter:
    """Writes payloads received on key expressions to one MCAP file, or a series of split files."""

    def __init__(self, options: WriterOptions, metadata: Mapping[str, Any] | None = None):
        self.options = options
        self.metadata = {str(k): _text(v) for k, v in (metadata or {}).items()}
        self.paths: list[str] = []
        self.written = 0
        self.unknown = 0
        self.bytes_closed = 0  # bytes of the files already closed
        self.channels: dict[tuple[str, str], ChannelStats] = {}
        self._sequence: dict[tuple[str, str], int] = {}
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[tuple[str, str], int] = {}
        self._writer: Writer | None = None
        self._stream = None
        self._file_first_log: int | None = None
        self._pending = 0  # payload bytes in the chunk in progress (not yet in tell())
        self._closed = False
        chunk = options.chunk_size
        if options.split_size_bytes is not None:
            # Keep a file's overshoot of the split size to a fraction of it.
            chunk = max(1024, min(chunk, options.split_size_bytes // 8))
        self._chunk_bytes = chunk
        self._open_next()

    # ------------------------------------------------------------------ files
    def _open_next(self) -> None:
        index = self.options.first_part + len(self.paths)
        path = split_path(self.options.path, index)
        folder = os.path.dirname(os.path.abspath(path))
        try:
            os.makedirs(folder, exist_ok=True)
            self._stream = open(path, "wb" if self.options.overwrite else "xb")
        except FileExistsError:
            raise RecordingError(f"{path!r} exists; not overwriting it (ask for --overwrite, or pick "
                                 f"another name)") from None
        except OSError as exc:
            raise RecordingError(f"cannot open {path!r} for writing: {exc.strerror}") from None
        self._writer = Writer(self._stream, chunk_size=self._chunk_bytes, compression=_COMPRESSION[self.options.compression])
        self._writer.start(profile=PROFILE, library="antnav-recorder")
        meta = dict(self.metadata)
        if index or self.options.splitting:
            meta["part"] = str(index)
        self._writer.add_metadata(METADATA_NAME, meta)
        self._schema_ids.clear()
        self._channel_ids.clear()
        self._file_first_log = None
        self._pending = 0
        self.paths.append(path)

    def _close_current(self) -> None:
        if self._writer is None:
            return
        try:
            self._writer.finish()
            self.bytes_closed += self._stream.tell()
            self._stream.close()
        except OSError as exc:
            raise RecordingError(f"cannot finish {self.paths[-1]!r}: {exc.strerror}") from None
        finally:
            self._writer = None
            self._stream = None

    def _due_for_split(self, log_time_ns: int) -> bool:
        if self._file_first_log is None:
            return False  # never leave a file empty
        size = self.options.split_size_bytes
        if size is not None and self._stream.tell() + self._pending >= size:
            return True
        dur = self.options.split_duration_s
        return dur is not None and log_time_ns - self._file_first_log >= dur * 1e9

    # ------------------------------------------------------------------ channels
    def _channel(self, key: str, schema: str) -> int:
        ident = (key, schema)
        cid = self._channel_ids.get(ident)
        if cid is not None:
            return cid
        sid = self._schema_ids.get(schema)
        if sid is None:
            if schema == UNKNOWN_SCHEMA:
                data = _UNKNOWN_SCHEMA_DATA
            else:
                data = json.dumps(BY_NAME[schema.split(".", 1)[1]].json_schema()).encode()
            sid = self._writer.register_schema(name=schema, encoding=SCHEMA_ENCODING, data=data)
            self._schema_ids[schema] = sid
        cid = self._writer.register_channel(topic=key, message_encoding=MESSAGE_ENCODING, schema_id=sid)
        self._channel_ids[ident] = cid
        if ident not in self.channels:
            self.channels[ident] = ChannelStats(topic=key, schema=schema)
        return cid

    # ------------------------------------------------------------------ API
    def write(self, key: str, payload: bytes, log_time_ns: int) -> str:
        """Write one payload received on `key` at `log_time_ns`; return the schema it went under."""
        if self._closed:
            raise RecordingError("write() after close()")
        type_name, stamp = peek_header(payload)
        schema = schema_for(key, type_name)
        if self._due_for_split(log_time_ns):
            self._close_current()
            self._open_next()
        cid = self._channel(key, schema)
        ident = (key, schema)
        seq = (self._sequence.get(ident, 0) % 0xFFFFFFFF) + 1
        self._sequence[ident] = seq
        try:
            self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=bytes(payload),
                                     publish_time=log_time_ns if stamp is None else stamp, sequence=seq)
        except OSError as exc:
            raise RecordingError(f"cannot write {self.paths[-1]!r}: {exc.strerror}") from None
        self._pending += len(payload) + 31  # message record overhead in the chunk
        if self._pending > self._chunk_bytes:
            self._pending = 0  # the writer closed the chunk: it is in tell() now
        if self._file_first_log is None:
            self._file_first_log = log_time_ns
        stats = self.channels[ident]
        if stats.count == 0:
            stats.first_log_ns = log_time_ns
        stats.count += 1
        stats.last_log_ns = log_time_ns
        self.written += 1
        if schema == UNKNOWN_SCHEMA:
            self.unknown += 1
        return schema

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (survives a killed process)."""
        if self._writer is None:
            return
        try:
            self._writer.flush()
        except OSError as exc:
            raise RecordingError(f"cannot flush {self.paths[-1]!r}: {exc.strerror}") from None
        self._pending = 0

    @property
    def bytes_written(self) -> int:
        current = self._stream.tell() + self._pending if self._stream is not None else 0
        return self.bytes_closed + current

    def close(self) -> list[str]:
        """Write the summary (index, statistics) of the current file and close it; return every path."""
        if not self._closed:
            self._closed = True
            self._close_current()
        return list(self.paths)

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _text(value: Any) -> str:
    """MCAP metadata values are strings: scalars as text, structures as JSON."""
    if isinstance(value, str):
        return value
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=str)
    return str(value)
