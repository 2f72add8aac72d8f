"""The mapper service: `scan` + `odom` -> `map` (the memory of what has been seen, docs/mapping.md).

Every scan goes into the memory, paired with the first odometry sample at or after its stamp (so
the pairing, and with it the whole map, depends on stamps only: `antnav replay FILE --stage
mapper` reproduces it). A `Map` is published for the first scan and then for every scan at least
`publish_period_s` after the last published one (by scan stamps; 0: after every scan, as lockstep
simulation needs). Parameters (profile block `services.mapper.params`): the fields of
`MapperParams`, plus `publish_period_s`.
"""
from __future__ import annotations

import collections
import logging
import math
from dataclasses import dataclass

import numpy as np

from antnav.messages import Map, Odometry, Scan
from antnav.services.mapper.errors import MapperError
from antnav.services.mapper.memory import OccupancyMemory, warmup
from antnav.services.mapper.params import MapperParams
from antnav.services.runtime import Service
from antnav.services.runtime.params import build_params, split_params


@dataclass(frozen=True)
class MapperStageParams:
    publish_period_s: float = 0.5

    def __post_init__(self):
        if isinstance(self.publish_period_s, bool) or not isinstance(self.publish_period_s, (int, float)) \
                or not (math.isfinite(self.publish_period_s) and self.publish_period_s >= 0):
            raise ValueError(f"publish_period_s must be a number >= 0, got {self.publish_period_s!r}")


def map_message(memory: OccupancyMemory, scan: Scan, odom: Odometry, stamp: int) -> Map:
    """The memory as a `Map`: the known part of the window (its changed cells and their margin)."""
    codes = memory.codes()
    box = memory.known_box()
    if box is None:
        r0 = r1 = c0 = c1 = 0
    else:
        m, n = memory.margin_cells, memory.size
        r0, r1 = max(0, box[0] - m), min(n, box[1] + m)
        c0, c1 = max(0, box[2] - m), min(n, box[3] + m)
    return Map(stamp=stamp, source_stamp=scan.stamp, odom_stamp=odom.stamp, scan_stamp=scan.stamp,
               resolution=memory.resolution, origin_x=float(memory.origin_x), origin_y=float(memory.origin_y),
               size=memory.size, row0=r0, col0=c0, cells=np.ascontiguousarray(codes[r0:r1, c0:c1]),
               x=odom.x, y=odom.y, yaw=odom.yaw, scans=memory.scans)


class MapperStage:
    """Pairs scans with odometry, integrates them and decides when to publish; no transport."""

    def __init__(self, params: MapperParams, stage: MapperStageParams):
        self.params, self.stage = params, stage
        self.memory: OccupancyMemory | None = None
        self.odoms: collections.deque[Odometry] = collections.deque(maxlen=256)
        self.pending: collections.deque[Scan] = collections.deque(maxlen=8)
        self.last_published: int | None = None  # scan stamp of the last Map
        self.unpaired = 0
        self.bad_scans = 0

    def add_odom(self, odom: Odometry, stamp: int) -> list[Map]:
        self.odoms.append(odom)
        return self._flush(stamp)

    def add_scan(self, scan: Scan, stamp: int) -> list[Map]:
        if len(self.pending) == self.pending.maxlen:
            self.unpaired += 1
        self.pending.append(scan)
        return self._flush(stamp)

    def _flush(self, stamp: int) -> list[Map]:
        out = []
        while self.pending:
            odom = next((o for o in self.odoms if o.stamp >= self.pending[0].stamp), None)
            if odom is None:
                break
            scan = self.pending.popleft()
            msg = self.integrate(scan, odom, max(stamp, scan.stamp))
            if msg is not None:
                out.append(msg)
        return out

    def integrate(self, scan: Scan, odom: Odometry, stamp: int) -> Map | None:
        """The algorithm of the stage: one scan into the memory, and the Map if one is due.
        A scan the memory cannot use is counted and dropped (MapperError is re-raised)."""
        if self.memory is None:
            self.memory = OccupancyMemory(self.params, (odom.x, odom.y))
        try:
            self.memory.integrate_scan(scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min,
                                       scan.range_max, (odom.x, odom.y, odom.yaw))
        except MapperError:
            self.bad_scans += 1
            raise
        period_ns = int(round(self.stage.publish_period_s * 1e9))
        if self.last_published is not None and scan.stamp - self.last_published < period_ns:
            return None
        self.last_published = scan.stamp
        return map_message(self.memory, scan, odom, stamp)


def stage_from_params(values: dict, where: str = "mapper") -> MapperStage:
    own, _ = split_params(values, (), where)
    stage_keys = {"publish_period_s"}
    stage = build_params(MapperStageParams, {k: v for k, v in own.items() if k in stage_keys}, where)
    params = build_params(MapperParams, {k: v for k, v in own.items() if k not in stage_keys}, where)
    return MapperStage(params, stage)


class MapperService(Service):
    name = "mapper"
    description = "scan + odom -> map (occupancy memory in the odometry frame, cleared where beams pass)"

    def setup(self) -> None:
        self.stage = stage_from_params(self.config.params)
        warmup()
        self.subscribe("odom", Odometry, self.on_odom)
        # every scan counts (no latest_only): the memory is the sum of all of them
        self.subscribe("scan", Scan, self.on_scan)

    def _publish(self, call) -> None:
        try:
            maps = call()
        except MapperError as exc:  # a scan that decodes but cannot be used (e.g. bad limits)
            self.log(logging.WARNING, "bad_scan", f"mapper: dropped a scan: {exc}")
            return
        for msg in maps:
            self.publish("map", msg)

    def on_odom(self, odom: Odometry) -> None:
        self._publish(lambda: self.stage.add_odom(odom, self.now_ns()))

    def on_scan(self, scan: Scan) -> None:
        self._publish(lambda: self.stage.add_scan(scan, self.now_ns()))

    def health_extra(self) -> dict:
        m = self.stage.memory
        return {"pending_scans": len(self.stage.pending), "unpaired_scans": self.stage.unpaired,
                "bad_scans": self.stage.bad_scans, "scans": m.scans if m else 0,
                "recentres": m.recentres if m else 0}


if __name__ == "__main__":
    raise SystemExit(MapperService.cli())
