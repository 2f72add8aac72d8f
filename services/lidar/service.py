"""The lidar service: a 2D LiDAR -> `scan`, in one frame and angle convention (docs/conventions.md).

Backends (`backend` parameter):
  sim      the simulator's ray-cast sweeps, received on `sim/scan` and republished on `scan`.
  rplidar  a Slamtec RPLIDAR on `port` (`scan_mode` standard or express, `express_mode` the working
           mode of an express scan, answered with express or dense capsules; `motor` dtr/pwm/none).
  ydlidar  an EAI YDLIDAR (X4/G4 family point packets) on `port` (`intensity` for a model with
           3-byte samples).
  replay   the scans of an MCAP recording (`file`; the first topic ending in `/scan`, or `topic`),
           published with their original spacing (times `rate`), re-stamped with the current time
           (`restamp`, default true, so that consumers judge their age as for a live sensor), and
           `loop` to start again at the end. Real logs imported with `antnav import carmen` play here.
A serial device is read on its own thread; each revolution is resampled onto `beams` uniform
beams (nearest sample per beam, closest range kept) and published with the revolution's end
time as its stamp (`stamp: end`), or the time of its first sample (`stamp: start`: the moment
the sweep began, to pair it with the odometry of that moment by stamp). Read errors are counted
in the health report and the backend reconnects.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import msgspec
import numpy as np

from antnav.messages import MessageError, Scan
from antnav.services.lidar.backends import LidarError, RawScan, bin_uniform
from antnav.services.runtime import Service
from antnav.services.runtime.params import build_params

BACKENDS = ("sim", "rplidar", "ydlidar", "replay")
STAMPS = ("end", "start")


@dataclass(frozen=True)
class LidarServiceParams:
    backend: str = "sim"
    port: str = ""
    baudrate: int = 115200
    beams: int = 720
    range_min: float = 0.15
    range_max: float = 12.0
    scan_mode: str = "standard"
    express_mode: int = 0  # rplidar express scans: the working mode requested (0 = legacy capsules)
    motor: str = "dtr"
    intensity: bool = False  # ydlidar: the model sends 3-byte samples with intensity
    read_timeout_s: float = 1.0
    stamp: str = "end"  # a device revolution's stamp: its last sample ("end") or its first ("start")
    # replay backend
    file: str = ""
    topic: str = ""
    rate: float = 1.0
    restamp: bool = True
    loop: bool = False

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.stamp not in STAMPS:
            raise ValueError(f"stamp must be one of {STAMPS}, got {self.stamp!r}")
        if self.backend in ("rplidar", "ydlidar") and not self.port:
            raise ValueError(f"the {self.backend} backend needs a port")
        if self.backend == "replay" and not self.file:
            raise ValueError("the replay backend needs a file (an MCAP recording)")
        if not self.rate > 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")
        if self.beams < 1 or not (0 <= self.range_min < self.range_max):
            raise ValueError("need beams >= 1 and 0 <= range_min < range_max")


def scan_from_raw(raw: RawScan, params: LidarServiceParams, seq: int, stamp: int) -> Scan:
    """A device revolution -> the uniform `Scan` message (ranges outside the limits per conventions).

    The beams sit on the simulator's full-circle lattice (`antnav.services.sim.scenario.LidarParams`):
    beam i at `-pi + i * 2 pi / beams`, so that a device and the `sim` backend publish the same
    angle for the same beam index. `bin_uniform` numbers its beams from `-pi + increment` to
    `+pi`; `+pi` and `-pi` are one direction, so its last beam becomes beam 0.
    """
    _angle_min, inc, ranges, intens = bin_uniform(raw, params.beams)
    angle_min, ranges, intens = -np.pi, np.roll(ranges, 1), np.roll(intens, 1)
    ranges = np.where(np.isfinite(ranges) & (ranges > params.range_max), np.inf, ranges).astype(np.float32)
    return Scan(stamp=stamp, seq=seq, angle_min=angle_min, angle_increment=inc, range_min=params.range_min,
                range_max=params.range_max, ranges=ranges, intensities=intens.astype(np.float32),
                scan_time=max(0.0, (raw.t_end_ns - raw.t_start_ns) / 1e9))


def make_serial_backend(p: LidarServiceParams):
    from antnav.services.lidar.serial_link import SerialParams

    serial = SerialParams(port=p.port, baudrate=p.baudrate)
    if p.backend == "rplidar":
        from antnav.services.lidar.rplidar_backend import RplidarBackend, RplidarParams

        return RplidarBackend(RplidarParams(serial=serial, scan_mode=p.scan_mode, express_mode=p.express_mode,
                                            motor=p.motor))
    from antnav.services.lidar.ydlidar_backend import YdlidarBackend, YdlidarParams

    return YdlidarBackend(YdlidarParams(serial=serial, intensity=p.intensity))


class LidarService(Service):
    name = "lidar"
    host = "robot"
    description = "2D LiDAR driver (sim, rplidar, ydlidar) -> scan"

    def setup(self) -> None:
        self.params = build_params(LidarServiceParams, self.config.params, "lidar")
        self.seq = 0
        self.read_errors = 0
        self.backend = None
        if self.params.backend == "sim":
            self.subscribe("sim/scan", Scan, self.on_sim_scan)
        elif self.params.backend == "replay":
            self.replayed = 0
            self._reader = threading.Thread(target=self._replay_loop, name="lidar-replay", daemon=True)
            self._reader.start()
        else:
            self.backend = make_serial_backend(self.params)
            self._reader = threading.Thread(target=self._read_loop, name="lidar-reader", daemon=True)
            self._reader.start()

    def on_sim_scan(self, scan: Scan) -> None:
        self.publish("scan", scan)

    def _read_loop(self) -> None:
        """Device thread: open, read revolutions, hand each to the loop; reopen on errors."""
        opened = False
        while not self.stopping:
            try:
                if not opened:
                    self.backend.open()
                    opened = True
                raw = self.backend.read_scan(self.params.read_timeout_s)
            except LidarError as exc:
                self.read_errors += 1
                self.log(logging.WARNING, "read", f"lidar: {exc!r}")
                self._stop.wait(0.2)
                continue
            if raw is not None and len(raw):
                self.post(lambda raw=raw: self._publish_raw(raw))
        if opened:
            try:
                self.backend.close()
            except LidarError:
                pass

    def _replay_loop(self) -> None:
        """Replay thread: the recording's scans at their recorded spacing, handed to the loop."""
        import time

        from antnav.services.runtime.mcapfile import iter_messages

        p = self.params
        while not self.stopping:
            t_first = None
            t_wall0 = time.monotonic()
            for channel, message in iter_messages(p.file):
                if not (channel.topic == p.topic if p.topic else channel.topic.endswith("/scan")):
                    continue
                t_first = message.log_time if t_first is None else t_first
                due = t_wall0 + (message.log_time - t_first) / 1e9 / p.rate
                if self._stop.wait(max(0.0, due - time.monotonic())):
                    return
                self.post(lambda data=message.data: self._publish_replayed(data))
            if not p.loop or t_first is None:
                return

    def _publish_replayed(self, data: bytes) -> None:
        try:
            scan = Scan.decode(data)
        except MessageError as exc:
            self.decode_errors += 1
            self.log(logging.WARNING, "replay", f"lidar: a recorded scan does not decode: {exc}")
            return
        if self.params.restamp:
            scan = msgspec.structs.replace(scan, stamp=self.now_ns(), seq=self.seq)
        self.seq += 1
        self.replayed += 1
        self.publish("scan", scan)

    def _publish_raw(self, raw: RawScan) -> None:
        stamp = self.now_ns()
        if self.params.stamp == "start":
            # The backend's times are time.monotonic_ns: move the stamp back by the sweep's age.
            stamp = max(0, stamp - (time.monotonic_ns() - raw.t_start_ns))
        self.publish("scan", scan_from_raw(raw, self.params, self.seq, stamp))
        self.seq += 1

    def health_extra(self) -> dict:
        extra = {"read_errors": self.read_errors}
        if self.backend is not None:
            extra.update({f"backend_{k}": v for k, v in self.backend.health.items()})
        return extra


if __name__ == "__main__":
    raise SystemExit(LidarService.cli())
