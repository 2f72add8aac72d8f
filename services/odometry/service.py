"""The odometry service: `wheel_ticks` -> `odom` (differential drive).

Parameters: the fields of `DiffDriveParams` (wheel radius, base, ticks per revolution, counter
width) and `initial_pose: [x, y, yaw]` (where the odometry frame puts the robot at start; the
simulator sets it to the scenario's start so that goals share the world frame).
"""
from __future__ import annotations

from antnav.messages import Odometry, WheelTicks
from antnav.services.odometry.diffdrive import DiffDriveOdometry, DiffDriveParams, OdometryError
from antnav.services.runtime.config import ConfigError
from antnav.services.runtime.params import build_params
from antnav.services.runtime.stage import Input, StageService, StageSpec


class OdometryStage:
    def __init__(self, params: DiffDriveParams, initial_pose=(0.0, 0.0, 0.0)):
        self.odo = DiffDriveOdometry(params)
        self.odo.reset_pose(*initial_pose)
        self.rejected = 0

    def on_ticks(self, ticks: WheelTicks, _now: int) -> list[Odometry]:
        try:
            x, y, yaw, v, w = self.odo.update(ticks.left, ticks.right, ticks.stamp)
        except OdometryError:
            self.rejected += 1
            return []
        return [Odometry(stamp=ticks.stamp, source_stamp=ticks.stamp, x=x, y=y, yaw=yaw, v=v, omega=w)]

    def health(self) -> dict:
        return {"rejected": self.rejected, "resets": self.odo.resets, "glitches": self.odo.glitches}

    def snapshot(self) -> dict:
        """The pose and counters: a restarted odometry service goes on from them (StageService)."""
        return self.odo.snapshot()

    def restore(self, state: dict) -> None:
        self.odo.restore(state)


def stage_from_params(values: dict, _seed: int = 0, where: str = "odometry") -> OdometryStage:
    values = dict(values or {})
    pose = values.pop("initial_pose", (0.0, 0.0, 0.0))
    if not (isinstance(pose, (list, tuple)) and len(pose) == 3 and all(isinstance(v, (int, float)) for v in pose)):
        raise ConfigError(f"{where}.initial_pose: expected [x, y, yaw], got {pose!r}")
    return OdometryStage(build_params(DiffDriveParams, values, where), tuple(float(v) for v in pose))


ODOMETRY = StageSpec(
    name="odometry", description="wheel ticks -> odometry (differential drive)", host="robot",
    inputs=(Input("wheel_ticks", WheelTicks, "on_ticks"),), outputs=(Odometry,), build=stage_from_params)


class OdometryService(StageService):
    spec = ODOMETRY


if __name__ == "__main__":
    raise SystemExit(OdometryService.cli())
