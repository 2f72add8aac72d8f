"""The perception service: `scan` + `odom` -> `grid` (the paper's local grid with the obstacle expansion).

Parameters (profile block `services.perception.params`): the fields of `PerceptionParams`,
plus `pairing` ("latest": use the newest odometry, for real time; "wait": hold a scan until an
odometry sample at or after its stamp has arrived, which is exact and deterministic, for
lockstep simulation and replay) and `max_odom_lag_s` (with "latest", refuse to pair a scan
with odometry older than this).
"""
from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from antnav.messages import Grid, Odometry, Scan
from antnav.services.perception.errors import GridTooLarge, PerceptionError
from antnav.services.perception.params import PerceptionParams
from antnav.services.perception.pipeline import build_grid, warmup as compile_kernels
from antnav.services.runtime.params import build_params, split_params
from antnav.services.runtime.stage import Input, StageService, StageSpec, by_stamp

PAIRINGS = ("latest", "wait")


@dataclass(frozen=True)
class PerceptionStageParams:
    pairing: str = "latest"
    max_odom_lag_s: float = 0.5

    def __post_init__(self):
        if self.pairing not in PAIRINGS:
            raise ValueError(f"pairing must be one of {PAIRINGS}, got {self.pairing!r}")
        if not self.max_odom_lag_s > 0:
            raise ValueError("max_odom_lag_s must be > 0")


def grid_message(scan: Scan, odom: Odometry, params: PerceptionParams, stamp: int) -> Grid:
    """The algorithm of the stage: one scan at the odometry pose -> the Grid message."""
    result = build_grid(scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                        (odom.x, odom.y, odom.yaw), params)
    g = result.grid
    return Grid(stamp=stamp, source_stamp=scan.stamp, odom_stamp=odom.stamp, resolution=g.resolution,
                origin_x=float(g.origin_x), origin_y=float(g.origin_y), robot_row=int(g.robot_row),
                robot_col=int(g.robot_col), x=odom.x, y=odom.y, yaw=odom.yaw, cells=g.cells.astype(np.int8),
                points=result.points.astype(np.float32))


class PerceptionStage:
    """Pairs scans with odometry and builds grids; no transport (used by the service and in process)."""

    def __init__(self, params: PerceptionParams, stage: PerceptionStageParams):
        self.params, self.stage = params, stage
        self.odoms: collections.deque[Odometry] = collections.deque(maxlen=256)
        self.pending: collections.deque[Scan] = collections.deque(maxlen=8)
        self.unpaired = 0
        self.odoms_in_order = True  # every odometry sample so far came in stamp order
        self.refused: dict[str, int] = {}  # scans that decode but cannot be used, by reason

    def warmup(self) -> None:
        """Compile the kernels before the first scan, so that it meets its budget."""
        compile_kernels()

    def on_odom(self, odom: Odometry, stamp: int) -> list[Grid]:
        if self.odoms and odom.stamp < self.odoms[-1].stamp:
            self.odoms_in_order = False  # from now on "wait" looks through them all
        self.odoms.append(odom)
        return self._flush(stamp)

    def on_scan(self, scan: Scan, stamp: int) -> list[Grid]:
        if len(self.pending) == self.pending.maxlen:
            self.unpaired += 1
        self.pending.append(scan)
        return self._flush(stamp)

    def health(self) -> dict:
        return {"pending_scans": len(self.pending), "unpaired_scans": self.unpaired,
                "bad_scans": sum(self.refused.values()), **{f"refused_{k}": n for k, n in self.refused.items()}}

    def _pair(self, scan: Scan) -> Odometry | None:
        if not self.odoms:
            return None
        if self.stage.pairing == "wait":  # the oldest sample at or after the scan
            if not self.odoms_in_order:
                return next((odom for odom in self.odoms if odom.stamp >= scan.stamp), None)
            if self.odoms[-1].stamp < scan.stamp:
                return None
            i = len(self.odoms) - 1  # in order: step back from the newest (the scan's is usually last)
            while i > 0 and self.odoms[i - 1].stamp >= scan.stamp:
                i -= 1
            return self.odoms[i]
        latest = self.odoms[-1]
        if (scan.stamp - latest.stamp) / 1e9 > self.stage.max_odom_lag_s:
            return None
        return latest

    def _flush(self, stamp: int) -> list[Grid]:
        out = []
        while self.pending:
            odom = self._pair(self.pending[0])
            if odom is None:
                break
            scan = self.pending.popleft()
            try:
                out.append(grid_message(scan, odom, self.params, max(stamp, scan.stamp)))
            except PerceptionError as exc:  # a scan that decodes but cannot be used (bad limits, too large)
                reason = "grid_too_large" if isinstance(exc, GridTooLarge) else "bad_scan"
                self.refused[reason] = self.refused.get(reason, 0) + 1
        return out


def stage_from_params(values: dict, _seed: int = 0, where: str = "perception") -> PerceptionStage:
    own, _ = split_params(values, (), where)
    stage_keys = {"pairing", "max_odom_lag_s"}
    stage = build_params(PerceptionStageParams, {k: v for k, v in own.items() if k in stage_keys}, where)
    params = build_params(PerceptionParams, {k: v for k, v in own.items() if k not in stage_keys}, where)
    return PerceptionStage(params, stage)


def replay(stage: PerceptionStage, rec: dict):
    """Each recorded grid rebuilt from the scan and the odometry it names."""
    scans, odoms = by_stamp(rec.get("scan", [])), by_stamp(rec.get("odom", []))
    for _t, grid in rec.get("grid", []):
        scan, odom = scans.get(grid.source_stamp), odoms.get(grid.odom_stamp)
        if scan is None or odom is None:
            yield grid, None, "its scan or odometry is not in the recording"
            continue
        yield grid, grid_message(scan, odom, stage.params, grid.stamp), None


PERCEPTION = StageSpec(
    name="perception", description="scan + odom -> local grid (Eq. 1, sectors, expansion)",
    inputs=(Input("odom", Odometry, "on_odom"),
            Input("scan", Scan, "on_scan", latest_only=lambda stage: stage.stage.pairing == "latest")),
    outputs=(Grid,), build=stage_from_params, replay=replay,
    prepare=compile_kernels)


class PerceptionService(StageService):
    spec = PERCEPTION


if __name__ == "__main__":
    raise SystemExit(PerceptionService.cli())
