"""The simulated robot's serial devices: an RPLIDAR and a ROSArduinoBridge controller on pseudo-terminals.

With `antnav sim --emulate-devices` the simulator process hosts both emulators
(`antnav.services.sim.emulators`), fed by its world, and the lidar and motor services run their real
`rplidar` and `serial` backends against the ptys, byte for byte as on the robot:

  LiDAR    each revolution's ranges are the world's ray-cast sweep at the moment the
           revolution starts (`World.scan()` on the scenario's beam angles); the emulator
           quantises them to the protocol (1/64 degree, 0.25 mm) and spreads the nodes over
           the revolution's period, as a spinning device does.
  motor    the emulator's wheel speeds (ticks per PID frame, so quantised to
           `2 pi pid_rate_hz / ticks_per_rev` rad/s) become the world's wheel set-points;
           its `e` replies report the world's encoder counts (with slip and noise).

The emulators run on their own threads while the service loop steps the world, so every
access to the world goes through one lock, which the sim service also holds while it steps.

Differences from the `sim` backends, all as on a real RPLIDAR: a return closer than
`range_min` (NaN in `World.scan()`) is sent as distance 0, which the backend reads as no
return; a scan reaches the pipeline one revolution period after it was taken; and only
real time is possible (the emulators keep their own wall-clock time, so lockstep is refused).
"""
from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np

from antnav.services.sim.emulators.motor_emulator import MotorEmulator, MotorEmulatorParams
from antnav.services.sim.emulators.rplidar_emulator import RplidarEmulator, RplidarEmulatorParams
from antnav.services.sim.scenario import Scenario

LIDAR_LINK = "rplidar"  # file names of the ports' symlinks inside the device folder
MOTOR_LINK = "motor"
# The ROSArduinoBridge firmware's default PID_RATE (frames per second).
PID_RATE_HZ = 30.0


@dataclass(frozen=True)
class DevicePaths:
    """Where the emulated devices appear: stable symlinks to the current ptys (like udev rules)."""

    lidar: str
    motor: str


def device_paths(device_dir: str) -> DevicePaths:
    """The port paths inside `device_dir` that the emulators create and the services open."""
    if not device_dir:
        raise ValueError("emulated devices need a folder for their port links (device_dir)")
    return DevicePaths(os.path.join(device_dir, LIDAR_LINK), os.path.join(device_dir, MOTOR_LINK))


def device_lidar_beams(scenario: Scenario) -> int:
    """Beams of the full-circle lattice the lidar service resamples the device's revolutions onto.

    A spinning LiDAR covers the full circle; the scenario's beam spacing is kept, so a partial
    fan lands on its own beams and the rest of the circle is NaN (no information).
    """
    lidar = scenario.lidar
    if lidar.full_circle or lidar.angle_increment <= 0:
        return lidar.beams
    return max(1, int(round(2.0 * math.pi / lidar.angle_increment)))


class SimDevices:
    """The two emulators on ptys, fed by a world that another thread steps under `lock`.

    `world` is a callable returning the current `World` (the service may replace its core);
    `on_wheels(left_rad_s, right_rad_s)` receives the controller's wheel speeds and is called
    with `lock` held.
    """

    def __init__(self, scenario: Scenario, world: Callable[[], object], on_wheels: Callable[[float, float], None],
                 lock: threading.Lock, device_dir: str, auto_stop_s: float = 2.0):
        self.paths = device_paths(device_dir)
        os.makedirs(device_dir, exist_ok=True)
        self._world, self._on_wheels, self._lock = world, on_wheels, lock
        lidar_params = RplidarEmulatorParams(scan_rate_hz=scenario.lidar.rate_hz)
        # auto_stop_s: the firmware's AUTO_STOP_INTERVAL (2 s by default; the simulator sets its
        # wheel timeout, so the emulated controller stops the wheels on its own as quickly)
        motor_params = MotorEmulatorParams(ticks_per_rev=float(scenario.robot.ticks_per_rev), pid_rate_hz=PID_RATE_HZ,
                                           auto_stop_s=auto_stop_s)
        self.lidar = RplidarEmulator(lidar_params, self._ranges, link=self.paths.lidar)
        self.motor = MotorEmulator(motor_params, wheel_sink=self._wheels, encoder_source=self._ticks,
                                   link=self.paths.motor)

    # -- the world's side, each called on an emulator thread ---------------------------------
    def _ranges(self) -> tuple[np.ndarray, np.ndarray]:
        with self._lock:
            world = self._world()
            return world.beam_angles, world.scan()

    def _wheels(self, left_rad_s: float, right_rad_s: float) -> None:
        with self._lock:
            self._on_wheels(left_rad_s, right_rad_s)

    def _ticks(self) -> tuple[int, int]:
        with self._lock:
            left, right = self._world().ticks()
        return int(left), int(right)

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> "SimDevices":
        self.lidar.start()
        self.motor.start()
        return self

    def stop(self) -> None:
        """End both emulators and remove their links (the hosts' ports then fail as if unplugged)."""
        self.lidar.stop()
        self.motor.stop()

    def health(self) -> dict:
        return {"device_lidar_revolutions": self.lidar.revolutions_sent,
                "device_motor_commands": len(self.motor.lines),
                "device_lidar_bytes_dropped": self.lidar.port.bytes_dropped}


__all__ = ["DevicePaths", "SimDevices", "device_lidar_beams", "device_paths", "PID_RATE_HZ"]
