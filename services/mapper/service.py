"""The mapper service: `scan` + `odom` -> `map` (the memory of what has been seen, docs/mapper.md).

Every scan goes into the memory, paired with the first odometry sample at or after its stamp (so
the pairing, and with it the whole map, depends on stamps only: `antnav replay FILE --stage
mapper` reproduces it). A `Map` is published for the first scan and then for every scan at least
`publish_period_s` after the last published one (by scan stamps; 0: after every scan, as lockstep
simulation needs). Parameters (profile block `services.mapper.params`): the fields of
`MapperParams`, plus `publish_period_s`. A scan the memory cannot use (bad limits, a pose too far
out) is counted by reason in Health (`bad_scans`) and dropped. The memory is checkpointed
(StageService): a restarted mapper goes on with what it had seen.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from antnav.messages import Map, Odometry, Scan
from antnav.services.mapper.errors import MapperError
from antnav.services.mapper.memory import OccupancyMemory, warmup as compile_kernels
from antnav.services.mapper.params import MapperParams
from antnav.services.runtime.params import build_params, split_params
from antnav.services.runtime.stage import Input, StageService, StageSpec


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
    return Map(stamp=stamp, source_stamp=scan.stamp, odom_stamp=odom.stamp,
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
        self.last_stamp = -1  # stamp of the last Map: every Map's is larger, so a stamp names one Map
        self.unpaired = 0
        self.bad_scans = 0

    def warmup(self) -> None:
        """Compile the memory's kernels before the first scan."""
        compile_kernels()

    def on_odom(self, odom: Odometry, now: int) -> list[Map]:
        self.odoms.append(odom)
        return self._flush(now)

    def on_scan(self, scan: Scan, now: int) -> list[Map]:
        if len(self.pending) == self.pending.maxlen:
            self.unpaired += 1
        self.pending.append(scan)
        return self._flush(now)

    def _flush(self, now: int) -> list[Map]:
        out = []
        while self.pending:
            odom = next((o for o in self.odoms if o.stamp >= self.pending[0].stamp), None)
            if odom is None:
                break
            scan = self.pending.popleft()
            try:
                msg = self.integrate(scan, odom, max(now, scan.stamp))
            except MapperError:  # a scan that decodes but cannot be used: counted, dropped
                self.bad_scans += 1
                continue
            if msg is not None:
                out.append(msg)
        return out

    def integrate(self, scan: Scan, odom: Odometry, stamp: int) -> Map | None:
        """The algorithm of the stage: one scan into the memory, and the Map if one is due.
        MapperError for a scan the memory cannot use (the memory is unchanged)."""
        if self.memory is None:
            self.memory = OccupancyMemory(self.params, (odom.x, odom.y))
        self.memory.integrate_scan(scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min,
                                   scan.range_max, (odom.x, odom.y, odom.yaw))
        period_ns = int(round(self.stage.publish_period_s * 1e9))
        if self.last_published is not None and scan.stamp - self.last_published < period_ns:
            return None
        self.last_published = scan.stamp
        self.last_stamp = max(stamp, self.last_stamp + 1)
        return map_message(self.memory, scan, odom, self.last_stamp)

    def health(self) -> dict:
        m = self.memory
        return {"pending_scans": len(self.pending), "unpaired_scans": self.unpaired, "bad_scans": self.bad_scans,
                "scans": m.scans if m else 0, "recentres": m.recentres if m else 0}

    def snapshot(self) -> dict:
        """The memory and the publishing clock: a restarted mapper goes on from them (StageService)."""
        return {"memory": self.memory.snapshot() if self.memory is not None else None,
                "last_published": self.last_published}

    def restore(self, state: dict) -> None:
        try:
            if state.get("memory") is not None:
                memory = OccupancyMemory(self.params)
                memory.restore(state["memory"])
                self.memory = memory
            last = state.get("last_published")
            self.last_published = None if last is None else int(last)
        except (MapperError, AttributeError, TypeError, ValueError):
            self.memory, self.last_published = None, None  # a checkpoint of other params: start afresh


def stage_from_params(values: dict, _seed: int = 0, where: str = "mapper") -> MapperStage:
    own, _ = split_params(values, (), where)
    stage_keys = {"publish_period_s"}
    stage = build_params(MapperStageParams, {k: v for k, v in own.items() if k in stage_keys}, where)
    params = build_params(MapperParams, {k: v for k, v in own.items() if k not in stage_keys}, where)
    return MapperStage(params, stage)


def replay(stage: MapperStage, rec: dict):
    """The memory rebuilt from every recorded scan in stamp order, each paired with the first
    odometry sample at or after it (as the service pairs them); each recorded map compared with
    the replayed mapper's map of the same scan."""
    recorded = {m.source_stamp: m for _t, m in rec.get("map", [])}
    odoms = sorted((o for _t, o in rec.get("odom", [])), key=lambda o: o.stamp)
    k = 0
    for scan in sorted((sc for _t, sc in rec.get("scan", [])), key=lambda sc: sc.stamp):
        while k < len(odoms) and odoms[k].stamp < scan.stamp:
            k += 1
        if k == len(odoms):
            break  # no odometry at or after this scan: the service could not have used it either
        want = recorded.pop(scan.stamp, None)
        try:
            out = stage.integrate(scan, odoms[k], want.stamp if want is not None else scan.stamp)
        except MapperError:
            out = None
        if want is not None:
            yield want, out, None if out is not None else "the replayed mapper published no map for this scan"
        elif out is not None:
            yield out, None, f"the replayed mapper published a map for scan {scan.stamp} that was not recorded"
    for want in recorded.values():
        yield want, None, "its scan or odometry is not in the recording"


MAPPER = StageSpec(
    name="mapper", description="scan + odom -> map (occupancy memory in the odometry frame, cleared where beams pass)",
    # every scan counts (no latest_only): the memory is the sum of all of them
    inputs=(Input("odom", Odometry, "on_odom"), Input("scan", Scan, "on_scan")),
    outputs=(Map,), build=stage_from_params, replay=replay,
    prepare=compile_kernels)


class MapperService(StageService):
    spec = MAPPER


if __name__ == "__main__":
    raise SystemExit(MapperService.cli())
