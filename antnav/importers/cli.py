"""`antnav import carmen LOG[.gz] -o OUT.mcap [--robot R]`: a real laser log as an antnav recording.

FLASER lines become `Scan` messages on `antnav/<robot>/scan` and ODOM lines `Odometry` on
`antnav/<robot>/odom`, both logged at their recorded time, so `antnav replay OUT.mcap` feeds the
real scans to perception with their original spacing. Beam angles, the no-return rule and the
time base are those of `antnav.importers.carmen` (docs/devices.md).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from antnav.messages import Odometry, Scan
from antnav.messages.keys import topic_key
from antnav.importers.carmen import CarmenOptions, CarmenReadError, LaserRecord, OdomRecord, parse_carmen
from antnav.services.runtime.mcapwriter import RecordingWriter, WriterOptions


def usable_stamps(records: list) -> bool:
    """The log's own times can order the messages only if they are positive and never go back."""
    stamps = [r.stamp_ns for r in records]
    return bool(stamps) and all(s > 0 for s in stamps) and all(b >= a for a, b in zip(stamps, stamps[1:]))


def import_carmen(log: str, out: str, robot: str = "carmen", options: CarmenOptions = CarmenOptions(),
                  period_s: float = 0.1) -> dict:
    """Write the log's scans and odometry to `out`; returns the counts and the reader's tallies.

    Time: the records' own timestamps when they are usable (positive, never decreasing). Some
    published logs have zeroed or scrambled times (the Orebro log's FLASER times are all 0); then
    record k of the file gets the time k * `period_s` (file order kept), and the summary says so.
    """
    with parse_carmen(log, options) as reader:
        records = list(reader)
        tallies = dict(reader.counts)
    own_time = usable_stamps(records)
    max_range = options.max_range if options.max_range is not None else options.default_max_range
    counts = {"scans": 0, "odometry": 0, "time_base": "log" if own_time else f"file order, {period_s} s apart"}
    scan_key, odom_key = topic_key(robot, "scan"), topic_key(robot, "odom")
    meta = {"robot": robot, "source": f"CARMEN log {log}", "importer": "antnav import carmen",
            "time_base": counts["time_base"]}
    with RecordingWriter(WriterOptions(path=out), metadata=meta) as writer:
        for k, rec in enumerate(records):
            stamp = rec.stamp_ns if own_time else int(round((k + 1) * period_s * 1e9))
            if isinstance(rec, LaserRecord):
                ranges = np.asarray(rec.ranges, np.float32)
                finite = ranges[np.isfinite(ranges)]
                msg = Scan(stamp=stamp, seq=counts["scans"], angle_min=float(rec.angle_min),
                           angle_increment=float(rec.angle_increment), range_min=0.0,
                           range_max=float(max(max_range, finite.max() if finite.size else 0.0)),
                           ranges=ranges, frame="front_laser")
                writer.write(scan_key, msg.encode(), stamp)
                counts["scans"] += 1
            elif isinstance(rec, OdomRecord):
                msg = Odometry(stamp=stamp, source_stamp=stamp, x=rec.x, y=rec.y, yaw=rec.theta, v=rec.tv,
                               omega=rec.rv)
                writer.write(odom_key, msg.encode(), stamp)
                counts["odometry"] += 1
    counts.update({f"lines_{k}": v for k, v in tallies.items()})
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="antnav import", description=__doc__.split("\n\n")[0])
    parser.add_argument("format", choices=["carmen"])
    parser.add_argument("log")
    parser.add_argument("-o", "--out", required=True)
    parser.add_argument("--robot", default="carmen")
    parser.add_argument("--max-range", type=float, default=None, help="readings at or beyond it are no return")
    args = parser.parse_args(argv)
    try:
        counts = import_carmen(args.log, args.out, args.robot, CarmenOptions(max_range=args.max_range))
    except CarmenReadError as exc:
        print(f"antnav import: {exc}", file=sys.stderr)
        return 1
    print(f"{counts['scans']} scans and {counts['odometry']} odometry messages -> {args.out} "
          f"(time base: {counts['time_base']})")
    return 0 if counts["scans"] else 1


if __name__ == "__main__":
    sys.exit(main())
