"""`antnav info FILE [--json]`: what an MCAP recording holds.

Topics (channels), message types (schema names), counts, rates, duration, start and end
times, metadata and a chunk / compression summary. An indexed file is described from its
summary and message indexes without decompressing a chunk; a file without a summary (its
writer was killed) is scanned record by record up to the first damaged one, and the output
says so and points at `antnav recover`.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
from typing import Any, Sequence


from antnav.services.runtime.mcapfile import Channel, McapFileError, Message, Metadata, Schema, ScanReport, channel_times, read_metadata, read_summary, scan_records


def _iso(ns: int | None) -> str | None:
    if not ns:
        return None
    return _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc).isoformat(timespec="milliseconds")


def _rate(count: int, first: int, last: int) -> float:
    """Mean rate between the first and the last message (n - 1 intervals), Hz."""
    if count < 2 or last <= first:
        return 0.0
    return (count - 1) / ((last - first) / 1e9)


def describe(path: str) -> dict[str, Any]:
    """Everything `antnav info` prints, as one JSON-ready dict."""
    summary = read_summary(path)
    out: dict[str, Any] = {"file": path, "size_bytes": os.path.getsize(path), "indexed": summary is not None}
    channels: list[dict[str, Any]] = []
    if summary is not None:
        stats = summary.statistics
        times = channel_times(path, summary)
        if times is None:  # no message indexes: fall back to reading the chunks
            times = _times_by_scan(path)
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            count, first, last = times.get(cid, (stats.channel_message_counts.get(cid, 0), 0, 0))
            channels.append(_channel_row(ch, schema, count, first, last))
        comp: dict[str, int] = {}
        for ci in summary.chunk_indexes:
            name = ci.compression or "none"
            comp[name] = comp.get(name, 0) + 1
        cbytes = sum(ci.compressed_size for ci in summary.chunk_indexes)
        ubytes = sum(ci.uncompressed_size for ci in summary.chunk_indexes)
        out.update(message_count=stats.message_count, start_ns=stats.message_start_time,
                   end_ns=stats.message_end_time)
        out["chunks"] = _chunk_row(len(summary.chunk_indexes), comp, cbytes, ubytes)
        out["metadata"] = read_metadata(path, summary)
    else:
        report = ScanReport(path)
        schemas: dict[int, Schema] = {}
        chans: dict[int, Channel] = {}
        per: dict[int, list[int]] = {}
        metadata: dict[str, dict[str, str]] = {}
        for rec in scan_records(path, report):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                chans[rec.id] = rec
            elif isinstance(rec, Message):
                entry = per.setdefault(rec.channel_id, [0, rec.log_time, rec.log_time])
                entry[0] += 1
                entry[1] = min(entry[1], rec.log_time)
                entry[2] = max(entry[2], rec.log_time)
            elif isinstance(rec, Metadata):
                metadata[rec.name] = dict(rec.metadata)
        for cid, ch in sorted(chans.items()):
            count, first, last = per.get(cid, (0, 0, 0))
            channels.append(_channel_row(ch, schemas.get(ch.schema_id), count, first, last))
        starts = [v[1] for v in per.values()]
        ends = [v[2] for v in per.values()]
        out.update(message_count=sum(v[0] for v in per.values()),
                   start_ns=min(starts) if starts else 0, end_ns=max(ends) if ends else 0)
        out["chunks"] = _chunk_row(report.chunks, report.compression, report.compressed_bytes,
                                   report.uncompressed_bytes)
        out["metadata"] = metadata
        out["scan"] = {"complete": report.complete, "stop_reason": report.stop_reason,
                       "good_bytes": report.good_bytes, "lost_bytes": report.lost_bytes}
        out["note"] = (f"no summary section (the writer did not finish); figures come from a scan of the "
                       f"complete records; {report.stop_reason}. Run `antnav recover {path} OUT.mcap` "
                       f"to write an indexed copy.")
    out["duration_s"] = (out["end_ns"] - out["start_ns"]) / 1e9 if out["message_count"] else 0.0
    out["start"] = _iso(out["start_ns"])
    out["end"] = _iso(out["end_ns"])
    out["channels"] = channels
    types: dict[str, int] = {}
    for row in channels:
        types[row["schema"]] = types.get(row["schema"], 0) + row["count"]
    out["types"] = types
    return out


def _times_by_scan(path: str) -> dict[int, tuple[int, int, int]]:
    per: dict[int, list[int]] = {}
    for rec in scan_records(path):
        if isinstance(rec, Message):
            entry = per.setdefault(rec.channel_id, [0, rec.log_time, rec.log_time])
            entry[0] += 1
            entry[1] = min(entry[1], rec.log_time)
            entry[2] = max(entry[2], rec.log_time)
    return {k: (a, b, c) for k, (a, b, c) in per.items()}


def _channel_row(ch: Channel, schema: Schema | None, count: int, first: int, last: int) -> dict[str, Any]:
    return {
        "id": ch.id, "topic": ch.topic, "message_encoding": ch.message_encoding,
        "schema": schema.name if schema is not None else "",
        "schema_encoding": schema.encoding if schema is not None else "",
        "count": count, "first_ns": first, "last_ns": last, "rate_hz": _rate(count, first, last),
    }


def _chunk_row(count: int, comp: dict[str, int], cbytes: int, ubytes: int) -> dict[str, Any]:
    return {"count": count, "compression": dict(comp), "compressed_bytes": cbytes, "uncompressed_bytes": ubytes,
            "ratio": (ubytes / cbytes) if cbytes else 0.0}


def format_text(info: dict[str, Any]) -> str:
    lines = [
        f"file:       {info['file']} ({info['size_bytes']} bytes)",
        f"indexed:    {'yes' if info['indexed'] else 'NO'}",
    ]
    if info.get("note"):
        lines.append(f"note:       {info['note']}")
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
    args = parser.parse_args(argv)
    try:
        info = describe(args.file)
    except (McapFileError, OSError) as exc:
        print(f"antnav info: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2, sort_keys=True))
    else:
        print(format_text(info))
    return 0


if __name__ == "__main__":
    sys.exit(main())
