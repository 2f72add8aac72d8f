"""`antnav info FILE [--json] [--check]`: what an MCAP recording holds.

Topics (channels), message types (schema names), counts, rates, duration, start and end times,
metadata and a chunk / compression summary, over every part of a split recording (FILE, then
FILE's `.1.mcap`, `.2.mcap` ... parts; docs/recording.md). Every record is read and checked
(chunk CRCs included), so the counts are what a reader can get out of the file: an unfinished
part (its writer was killed) is read up to where it ends, and damage is stepped over and
reported. With --check every payload is also decoded with the message contract, and what does
not decode is counted per topic.

Exit code: 0 when every part reads in full (an unfinished end is noted, on stderr too), 1 when
damage was skipped or payloads do not decode (one line on stderr says what), 2 when the file
cannot be read at all.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
from typing import Any, Sequence

from antnav.services.runtime.mcapfile import (Channel, McapFileError, Message, Metadata, Schema, ScanReport,
                                              decode_recorded, parts_of, read_summary, scan_records)


def _iso(ns: int | None) -> str | None:
    if not ns:
        return None
    return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc).isoformat(timespec="milliseconds")


def _rate(count: int, first: int, last: int) -> float:
    """Mean rate between the first and the last message (n - 1 intervals), Hz."""
    if count < 2 or last <= first:
        return 0.0
    return (count - 1) / ((last - first) / 1e9)


def describe(path: str, check: bool = False) -> dict[str, Any]:
    """Everything `antnav info` prints, as one JSON-ready dict, over every part of `path`."""
    if not os.path.exists(path):
        raise McapFileError(f"cannot open {path!r}: No such file or directory")
    parts = parts_of(path)
    rows: dict[tuple[str, str], dict[str, Any]] = {}  # (topic, schema) -> channel row
    metadata: dict[str, dict[str, str]] = {}
    comp: dict[str, int] = {}
    chunk_count = cbytes = ubytes = 0
    undecodable: dict[str, int] = {}
    part_rows = []
    reports = []
    for part in parts:
        indexed = read_summary(part) is not None
        report = ScanReport(part)
        schemas: dict[int, Schema] = {}
        chans: dict[int, tuple[Channel, dict]] = {}
        for rec in scan_records(part, report):
            if isinstance(rec, Schema):
                schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                if rec.id not in chans:
                    schema = schemas.get(rec.schema_id)
                    name = schema.name if schema is not None else ""
                    row = rows.setdefault((rec.topic, name), {
                        "id": rec.id, "topic": rec.topic, "message_encoding": rec.message_encoding,
                        "schema": name, "schema_encoding": schema.encoding if schema is not None else "",
                        "count": 0, "first_ns": 0, "last_ns": 0})
                    chans[rec.id] = (rec, row)
            elif isinstance(rec, Message):
                entry = chans.get(rec.channel_id)
                if entry is None:
                    continue
                channel, row = entry
                if row["count"] == 0:
                    row["first_ns"] = row["last_ns"] = rec.log_time
                row["count"] += 1
                row["first_ns"] = min(row["first_ns"], rec.log_time)
                row["last_ns"] = max(row["last_ns"], rec.log_time)
                if check and row["schema"].startswith("antnav.") and row["schema"] != "antnav.Unknown":
                    decode_recorded(channel.topic, rec.data, undecodable)
            elif isinstance(rec, Metadata):
                metadata.setdefault(rec.name, dict(rec.metadata))
        reports.append(report)
        chunk_count += report.chunks
        cbytes += report.compressed_bytes
        ubytes += report.uncompressed_bytes
        for name, n in report.compression.items():
            comp[name] = comp.get(name, 0) + n
        part_rows.append({"file": part, "size_bytes": report.size, "indexed": indexed, "complete": report.complete,
                          "messages": report.messages, "stop_reason": report.stop_reason,
                          "damage": report.damage_text(), "lost_bytes": report.lost_bytes})
    channels = sorted(rows.values(), key=lambda r: (r["id"], r["topic"], r["schema"]))
    for row in channels:
        row["rate_hz"] = _rate(row["count"], row["first_ns"], row["last_ns"])
    counted = [r for r in channels if r["count"]]
    out: dict[str, Any] = {
        "file": path, "size_bytes": sum(p["size_bytes"] for p in part_rows),
        "indexed": all(p["indexed"] for p in part_rows), "parts": part_rows,
        "message_count": sum(r["count"] for r in channels),
        "start_ns": min((r["first_ns"] for r in counted), default=0),
        "end_ns": max((r["last_ns"] for r in counted), default=0),
        "chunks": _chunk_row(chunk_count, comp, cbytes, ubytes), "metadata": metadata,
    }
    unfinished = [r for r in reports if not r.complete]
    if unfinished:
        first = unfinished[0]
        out["scan"] = {"complete": False, "stop_reason": first.stop_reason, "good_bytes": first.good_bytes,
                       "lost_bytes": first.lost_bytes}
        out["note"] = (f"{len(unfinished)} part(s) without a summary (the writer did not finish), read up to "
                       f"where they end ({os.path.basename(first.path)}: {first.stop_reason}). Run "
                       f"`antnav recover {first.path} OUT.mcap` for an indexed copy.")
    damage = [f"{os.path.basename(r.path)}: {r.damage_text()}" for r in reports if r.damaged]
    if undecodable:
        damage.append(f"{sum(undecodable.values())} payload(s) do not decode with the contract "
                      f"({', '.join(f'{k} x{v}' for k, v in sorted(undecodable.items()))})")
    out["damage"] = "; ".join(damage)
    out["undecodable"] = undecodable
    out["duration_s"] = (out["end_ns"] - out["start_ns"]) / 1e9 if out["message_count"] else 0.0
    out["start"] = _iso(out["start_ns"])
    out["end"] = _iso(out["end_ns"])
    out["channels"] = channels
    types: dict[str, int] = {}
    for row in channels:
        types[row["schema"]] = types.get(row["schema"], 0) + row["count"]
    out["types"] = types
    return out


def _chunk_row(count: int, comp: dict[str, int], cbytes: int, ubytes: int) -> dict[str, Any]:
    return {"count": count, "compression": dict(comp), "compressed_bytes": cbytes, "uncompressed_bytes": ubytes,
            "ratio": (ubytes / cbytes) if cbytes else 0.0}


def format_text(info: dict[str, Any]) -> str:
    lines = [
        f"file:       {info['file']} ({info['size_bytes']} bytes)",
        f"indexed:    {'yes' if info['indexed'] else 'NO'}",
    ]
    if len(info["parts"]) > 1:
        lines.append(f"parts:      {len(info['parts'])}")
        for p in info["parts"]:
            state = "indexed" if p["indexed"] else ("complete" if p["complete"] else "unfinished")
            lines.append(f"  {p['file']}: {p['messages']} msgs, {p['size_bytes']} bytes, {state}"
                         + (f", damaged: {p['damage']}" if p["damage"] else ""))
    if info.get("note"):
        lines.append(f"note:       {info['note']}")
    if info.get("damage"):
        lines.append(f"damage:     {info['damage']}")
    lines += [
        f"messages:   {info['message_count']}",
        f"start:      {info['start'] or '-'}",
        f"end:        {info['end'] or '-'}",
        f"duration:   {info['duration_s']:.3f} s",
    ]
    ch = info["chunks"]
    comp = ", ".join(f"{k}: {v}" for k, v in sorted(ch["compression"].items())) or "-"
    lines.append(f"chunks:     {ch['count']} ({comp}); {ch['compressed_bytes']} bytes compressed from "
                 f"{ch['uncompressed_bytes']} (ratio {ch['ratio']:.2f})")
    lines.append("channels:")
    width = max([len(r["topic"]) for r in info["channels"]] + [5])
    for r in info["channels"]:
        lines.append(f"  {r['topic']:<{width}}  {r['schema']:<20} {r['count']:>9} msgs  {r['rate_hz']:9.2f} Hz  "
                     f"({r['message_encoding']} / {r['schema_encoding']})")
    lines.append("types:")
    for name, count in sorted(info["types"].items()):
        lines.append(f"  {name:<20} {count:>9}")
    lines.append("metadata:")
    for name, values in sorted(info["metadata"].items()):
        lines.append(f"  {name}:")
        for k, v in sorted(values.items()):
            text = v if "\n" not in v else v.replace("\n", "\n" + " " * (6 + len(k)))
            lines.append(f"    {k}: {text}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav info", description=__doc__.splitlines()[0])
    parser.add_argument("file", metavar="FILE")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--check", action="store_true",
                        help="also decode every payload with the message contract and count what does not decode")
    args = parser.parse_args(argv)
    try:
        info = describe(args.file, check=args.check)
    except McapFileError as exc:
        print(f"antnav info: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2, sort_keys=True))
    else:
        print(format_text(info))
    sys.stdout.flush()
    if info["damage"]:
        print(f"antnav info: {args.file} is damaged: {info['damage']}", file=sys.stderr)
        return 1
    if info.get("note"):
        print(f"antnav info: {info['note']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
