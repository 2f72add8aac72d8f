"""The odometry service: `wheel_ticks` -> `odom` (differential drive).

Parameters: the fields of `DiffDriveParams` (wheel radius, base, ticks per revolution, counter
width) and `initial_pose: [x, y, yaw]` (where the odometry frame puts the robot at start; the
simulator sets it to the scenario's start so that goals share the world frame).
"""
from __future__ import annotations

from antnav.messages import Odometry, WheelTicks
from antnav.services.odometry.diffdrive import DiffDriveOdometry, DiffDriveParams, OdometryError
from antnav.services.runtime import Service
from antnav.services.runtime.config import ConfigError
from antnav.services.runtime.params import build_params


class OdometryStage:
    def __init__(self, params: DiffDriveParams, initial_pose=(0.0, 0.0, 0.0)):
        self.odo = DiffDriveOdometry(params)
        self.odo.reset_pose(*initial_pose)
        self.rejected = 0

    def add_ticks(self, ticks: WheelTicks) -> Odometry | None:
        try:
            x, y, yaw, v, w = self.odo.update(ticks.left, ticks.right, ticks.stamp)
        except OdometryError:
            self.rejected += 1
            return None
        return Odometry(stamp=ticks.stamp, source_stamp=ticks.stamp, x=x, y=y, yaw=yaw, v=v, omega=w)


def stage_from_params(values: dict, where: str = "odometry") -> OdometryStage:
    values = dict(values or {})
    pose = values.pop("initial_pose", (0.0, 0.0, 0.0))
    if not (isinstance(pose, (list, tuple)) and len(pose) == 3 and all(isinstance(v, (int, float)) for v in pose)):
        raise ConfigError(f"{where}.initial_pose: expected [x, y, yaw], got {pose!r}")
    return OdometryStage(build_params(DiffDriveParams, values, where), tuple(float(v) for v in pose))


class OdometryService(Service):
    name = "odometry"
    description = "wheel ticks -> odometry (differential drive)"

    def setup(self) -> None:
        self.stage = stage_from_params(self.config.params)
        state = self.load_checkpoint()  # a restart in the same launcher run goes on from its pose
        if state is not None:
            self.stage.odo.restore(state)
        self.subscribe("wheel_ticks", WheelTicks, self.on_ticks)

    def on_ticks(self, ticks: WheelTicks) -> None:
        odom = self.stage.add_ticks(ticks)
        if odom is not None:
            self.publish("odom", odom)
            self.checkpoint(self.stage.odo.snapshot())

    def teardown(self) -> None:
        self.drop_checkpoint()

    def health_extra(self) -> dict:
        return {"rejected": self.stage.rejected, "resets": self.stage.odo.resets,
                "glitches": self.stage.odo.glitches}


if __name__ == "__main__":
    raise SystemExit(OdometryService.cli())
