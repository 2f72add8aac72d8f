"""`antnav import carmen LOG[.gz] -o OUT.mcap [--robot R] [--period S]`: a real laser log as an antnav recording.

Front-laser records (FLASER, ROBOTLASER1) become `Scan` messages on `antnav/<robot>/scan`,
rear-laser records (RLASER) on `antnav/<robot>/scan_rear`, and the odometry `Odometry` on
`antnav/<robot>/odom`, every message logged at its stamp. The time base is chosen for the whole
log and stated in the recording's metadata (`time_base`, docs/devices.md):

* the log's own times where the laser records have them: the IPC timestamp, the logger
  timestamp, or the IPC timestamp with the logger's where the IPC one is 0 — whichever of the
  three is positive and never goes back over every laser record, and among those the one with
  the most distinct values (a log that prints `1.13486e+09` keeps 10 s steps in one field and
  full precision in the other);
* otherwise (every laser time 0, or times that jump back: the Freiburg "corrected" logs),
  the file order, the laser records `--period` seconds apart (default 0.2 s), from 0.

Odometry: the ODOM lines where they have a usable time in that base (positive, within a minute
of the laser times, never going back); otherwise (no usable ODOM time, as in the corrected logs,
whose ODOM lines repeat the laser line's pose with a zero or uninitialised time) the odometry pose
every laser line carries, at the laser record's time. The summary says which, and counts what
was skipped and why.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field

import numpy as np

from antnav.messages import Odometry, Scan
from antnav.messages.keys import topic_key
from antnav.importers.carmen import CarmenOptions, ImporterError, LaserRecord, OdomRecord, parse_carmen
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions

TIME_FIELDS = ("ipc", "logger", "ipc, or logger where ipc is 0")
MAX_STAMP_NS = 2**63 - 1
ODOM_WINDOW_NS = 60 * 10**9  # an ODOM time further than this from the laser times is not one of them
TOPICS = {"front": "scan", "rear": "scan_rear"}


def record_time(rec, which: str) -> int:
    """One record's time in the named field (0: the log has none there)."""
    if which == "ipc":
        return rec.ipc_ns
    if which == "logger":
        return rec.logger_ns
    return rec.ipc_ns if rec.ipc_ns > 0 else rec.logger_ns


def usable(times: list[int]) -> bool:
    """Times a recording can be ordered by: positive, stampable, never going back."""
    return bool(times) and all(0 < t <= MAX_STAMP_NS for t in times) and all(b >= a for a, b in zip(times, times[1:]))


def choose_time_base(lasers: list[LaserRecord]) -> str | None:
    """The timestamp field of the log (see the module docstring), or None for the file order."""
    best, best_distinct = None, 0
    for which in TIME_FIELDS:
        times = [record_time(r, which) for r in lasers]
        if usable(times) and len(set(times)) > best_distinct:
            best, best_distinct = which, len(set(times))
    return best


@dataclass
class ImportSummary:
    """What an import wrote and what it left out, and why."""

    out: str
    time_base: str
    odometry_source: str
    written: dict = field(default_factory=dict)  # topic -> messages
    skipped: dict = field(default_factory=dict)  # reason -> lines
    malformed_lines: list = field(default_factory=list)
    no_return_readings: int = 0

    def lines(self) -> list[str]:
        out = [f"wrote {', '.join(f'{n} {t}' for t, n in self.written.items()) or 'nothing'} -> {self.out}",
               f"time base: {self.time_base}", f"odometry: {self.odometry_source}",
               f"no-return readings (set to inf): {self.no_return_readings}"]
        for reason, n in self.skipped.items():
            out.append(f"skipped {n} lines: {reason}")
        if self.malformed_lines:
            out.append(f"malformed lines (first): {', '.join(map(str, self.malformed_lines))}")
        return out


def import_carmen(log: str, out: str, robot: str = "carmen", options: CarmenOptions = CarmenOptions(),
                  period_s: float = 0.2) -> ImportSummary:
    """Write the log's scans and odometry to `out` (see the module docstring)."""
    with parse_carmen(log, options) as reader:
        records = list(reader)
        counts, skipped_types, malformed = dict(reader.counts), dict(reader.skipped_types), list(reader.malformed_lines)
    lasers = [r for r in records if isinstance(r, LaserRecord)]
    odoms = [r for r in records if isinstance(r, OdomRecord)]
    if not lasers:
        raise ImporterError(f"{log}: no laser record (FLASER, RLASER or ROBOTLASER1) to import; "
                            f"it holds {counts['ODOM']} ODOM lines and {counts['skipped']} of other types")
    which = choose_time_base(lasers)
    if which is None:
        laser_time = {id(r): int(round((k + 1) * period_s * 1e9)) for k, r in enumerate(lasers)}
        time_base = f"file order, laser records {period_s} s apart (the log's laser times are 0 or go back)"
    else:
        laser_time = {id(r): record_time(r, which) for r in lasers}
        time_base = f"log ({which} timestamps)"

    # ODOM lines that have a time in this base, kept in file order while they never go back
    odom_times: list[tuple[OdomRecord, int]] = []
    if which is not None:
        lo, hi = min(laser_time.values()) - ODOM_WINDOW_NS, max(laser_time.values()) + ODOM_WINDOW_NS
        for rec in odoms:
            t = record_time(rec, which)
            if lo <= t <= hi and t > 0 and (not odom_times or t >= odom_times[-1][1]):
                odom_times.append((rec, t))
    summary = ImportSummary(out=out, time_base=time_base, odometry_source="")
    if odom_times:
        summary.odometry_source = f"{len(odom_times)} ODOM lines"
        if len(odom_times) < len(odoms):
            summary.skipped["ODOM without a usable time"] = len(odoms) - len(odom_times)
    else:
        summary.odometry_source = "the odometry pose of each laser record, at its time (no ODOM line has a usable time)"
        if odoms:
            summary.skipped["ODOM without a usable time (odometry taken from the laser records)"] = len(odoms)
    for kind, n in sorted(skipped_types.items()):
        summary.skipped[f"{kind} (not a record antnav imports)"] = n
    summary.malformed_lines = malformed
    if counts["malformed"]:
        summary.skipped["malformed (wrong field count or not a number)"] = counts["malformed"]
    summary.no_return_readings = counts["no_return"]

    # every message at its stamp, in time order (file order among equal times)
    timeline: list[tuple[int, int, str, object]] = []
    seqs = dict.fromkeys(TOPICS.values(), 0)
    for k, rec in enumerate(lasers):
        stamp = laser_time[id(rec)]
        topic = TOPICS[rec.laser]
        finite = rec.ranges[np.isfinite(rec.ranges)]
        scan = Scan(stamp=stamp, seq=seqs[topic], angle_min=float(rec.angle_min),
                    angle_increment=float(rec.angle_increment), range_min=0.0,
                    range_max=float(max(rec.max_range, finite.max() if finite.size else 0.0)),
                    ranges=np.asarray(rec.ranges, np.float32), frame=f"{rec.laser}_laser")
        seqs[topic] += 1
        timeline.append((stamp, rec.line, topic, scan))
        if not odom_times:
            x, y, yaw = rec.odom_pose
            timeline.append((stamp, rec.line, "odom", Odometry(stamp=stamp, source_stamp=stamp, x=x, y=y, yaw=yaw)))
    for rec, stamp in odom_times:
        timeline.append((stamp, rec.line, "odom", Odometry(stamp=stamp, source_stamp=stamp, x=rec.x, y=rec.y,
                                                           yaw=rec.theta, v=rec.tv, omega=rec.rv)))
    timeline.sort(key=lambda item: (item[0], item[1]))
    meta = {"robot": robot, "source": f"CARMEN log {log}", "importer": "antnav import carmen",
            "time_base": "log" if which is not None else "synthetic", "time_base_detail": time_base,
            "odometry_source": summary.odometry_source}
    with RecordingWriter(WriterOptions(path=out), metadata=meta) as writer:
        for stamp, _line, topic, msg in timeline:
            writer.write(topic_key(robot, topic), msg.encode(), stamp)
            summary.written[topic] = summary.written.get(topic, 0) + 1
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav import", description=__doc__.split("\n\n")[0])
    parser.add_argument("format", choices=["carmen"])
    parser.add_argument("log")
    parser.add_argument("-o", "--out", required=True)
    parser.add_argument("--robot", default="carmen")
    parser.add_argument("--max-range", type=float, default=None, help="readings at or beyond it are no return")
    parser.add_argument("--period", type=float, default=0.2,
                        help="seconds between laser records when the log has no usable times (default 0.2)")
    args = parser.parse_args(argv)
    if not args.period > 0:
        parser.error("--period must be > 0")
    try:
        summary = import_carmen(args.log, args.out, args.robot, CarmenOptions(max_range=args.max_range), args.period)
    except (ImporterError, ValueError) as exc:  # a log that cannot be read or is not CARMEN
        print(f"antnav import: {exc}", file=sys.stderr)
        return 2
    print("\n".join(summary.lines()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
