"""CARMEN log reader: FLASER (front laser) and ODOM records, plain or gzip-compressed.

Pure (no transport imports). Line formats (one record per line, fields separated by
white space)::

    FLASER n r1 .. rn  x y theta  odom_x odom_y odom_theta  ipc_timestamp host logger_timestamp
    ODOM   x y theta  tv rv accel  ipc_timestamp host logger_timestamp
    PARAM  name value ...

Choices, documented in docs/devices.md:

* Beam angles: CARMEN lasers (SICK LMS) cover a field of view centred forward,
  counter-clockwise from -fov/2 to +fov/2 *inclusive*, so the spacing is
  ``fov / (n - 1)``: 181 beams over 180 degrees are the SICK's 1-degree mode (361
  beams its 0.5-degree mode); ``fov / n`` fits no SICK mode. The field of view
  is 180 degrees unless a ``PARAM laser_front_laser_fov`` (degrees) says
  otherwise, and ``PARAM laser_front_laser_resolution`` (degrees) overrides the
  spacing.
* No return: a range ``>= max_range`` is ``inf``. ``max_range`` is the option if
  given, else ``PARAM robot_front_laser_max`` / ``laser_front_laser_max_range``,
  else ``default_max_range`` (50 m). Besides, SICK scanners report errors and
  overflow as the top few codes of their range (the log
  ``orebro-corrected`` has 968 readings of 32.759 to 32.767 m, the 15-bit mm
  mode's 32767 and just below, and none between 32.63 and 32.759 m). Readings
  within 8 units (mm, or cm for the 80 m mode) below a top in ``sick_code_tops``
  (default 32.767 m and 81.91 m) are no return as well. The 8 m mode's top
  (8.191 m) is not in the default: that log also holds real readings at 8.183 to
  8.196 m; add it for a log recorded in the 8 m mode.
* Time: ``ipc_timestamp`` (seconds) -> ``stamp_ns``; the logger's time is kept
  as ``logger_stamp_ns``.

Malformed lines (a wrong field count, a non-number) are counted and skipped;
lines of other types (NEFF, TRUEPOS, RAWLASER, comments) are counted as skipped.
Only a file that cannot be read raises :class:`CarmenReadError`.
"""
from __future__ import annotations

import gzip
import io
import math
import os
import zlib
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from typing import IO, Iterator, Union

import numpy as np

GZIP_MAGIC = b"\x1f\x8b"
SICK_CODE_BAND = 8  # units (mm or cm) below a SICK mode's top value that carry codes


class ImporterError(Exception):
    """Base of the importers' errors."""


class CarmenReadError(ImporterError):
    """The log cannot be opened or read (missing, permissions, corrupt compression)."""


@dataclass(frozen=True)
class CarmenOptions:
    """How to turn a CARMEN log into scans."""

    max_range: float | None = None  # None: from PARAM, else default_max_range
    default_max_range: float = 50.0
    sick_code_tops: tuple[float, ...] = (32.767, 81.91)  # m; () disables the code bands
    fov_deg: float | None = None  # None: from PARAM laser_front_laser_fov, else 180

    def __post_init__(self) -> None:
        if self.max_range is not None and not self.max_range > 0:
            raise ValueError(f"max_range must be positive, got {self.max_range}")
        if not self.default_max_range > 0:
            raise ValueError(f"default_max_range must be positive, got {self.default_max_range}")
        if any(not t > 0 for t in self.sick_code_tops):
            raise ValueError(f"sick_code_tops must be positive ranges, got {self.sick_code_tops}")
        if self.fov_deg is not None and not 0 < self.fov_deg <= 360:
            raise ValueError(f"fov_deg must be in (0, 360], got {self.fov_deg}")


@dataclass(frozen=True)
class LaserRecord:
    """One FLASER line."""

    ranges: np.ndarray  # float32 m, inf = no return
    angle_min: float  # rad, CCW from the robot's +x
    angle_increment: float  # rad
    pose: tuple[float, float, float]  # laser pose (x, y, theta) as logged (corrected)
    odom_pose: tuple[float, float, float]  # raw odometry (x, y, theta)
    stamp_ns: int
    logger_stamp_ns: int
    host: str

    @property
    def angles(self) -> np.ndarray:
        return (self.angle_min + self.angle_increment * np.arange(len(self.ranges))).astype(np.float32)


@dataclass(frozen=True)
class OdomRecord:
    """One ODOM line: pose, translational / rotational velocity, acceleration."""

    x: float
    y: float
    theta: float
    tv: float
    rv: float
    accel: float
    stamp_ns: int
    logger_stamp_ns: int
    host: str


Record = Union[LaserRecord, OdomRecord]


def seconds_to_ns(text: str) -> int:
    """Decimal seconds -> integer nanoseconds without float rounding."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise ValueError(f"not a timestamp: {text!r}") from None
    if not value.is_finite():
        raise ValueError(f"not a finite timestamp: {text!r}")
    return int((value * 1_000_000_000).to_integral_value())


def _finite(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {text!r}")
    return v


class CarmenReader:
    """Iterator over the records of one log; ``counts`` tallies what it saw."""

    def __init__(self, source: Union[str, os.PathLike, IO], options: CarmenOptions = CarmenOptions()) -> None:
        self.options = options
        self.params: dict[str, str] = {}
        self.counts = {"FLASER": 0, "ODOM": 0, "PARAM": 0, "skipped": 0, "malformed": 0, "no_return": 0}
        self._text = self._open(source)
        self._iter = self._records()

    @staticmethod
    def _open(source) -> io.TextIOBase:
        try:
            if isinstance(source, (str, os.PathLike)):
                raw = open(source, "rb")
            else:
                raw = source
                if isinstance(raw, io.TextIOBase):
                    return raw
            head = raw.peek(2)[:2] if hasattr(raw, "peek") else b""
            if not head and hasattr(raw, "seek") and raw.seekable():
                pos = raw.tell()
                head = raw.read(2)
                raw.seek(pos)
            if head == GZIP_MAGIC:
                raw = gzip.GzipFile(fileobj=raw, mode="rb")
            return io.TextIOWrapper(raw, encoding="ascii", errors="replace", newline=None)
        except OSError as exc:
            raise CarmenReadError(f"cannot open CARMEN log {source!r}: {exc}") from exc

    def __iter__(self) -> "CarmenReader":
        return self

    def __next__(self) -> Record:
        return next(self._iter)

    def close(self) -> None:
        self._text.close()

    def __enter__(self) -> "CarmenReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _lines(self) -> Iterator[str]:
        try:
            for line in self._text:
                yield line
        except (OSError, EOFError, zlib.error) as exc:
            raise CarmenReadError(f"CARMEN log unreadable after {sum(self.counts.values())} lines: {exc}") from exc

    def _records(self) -> Iterator[Record]:
        for line in self._lines():
            parts = line.split()
            if not parts:
                continue
            kind = parts[0]
            try:
                if kind == "FLASER":
                    rec = self._laser(parts)
                elif kind == "ODOM":
                    rec = self._odom(parts)
                elif kind == "PARAM" and len(parts) >= 3:
                    self.params[parts[1]] = parts[2]
                    self.counts["PARAM"] += 1
                    continue
                else:
                    self.counts["skipped"] += 1
                    continue
            except (ValueError, IndexError):
                self.counts["malformed"] += 1
                continue
            self.counts[kind] += 1
            yield rec

    # -- record types -----------------------------------------------------------------
    def _max_range(self) -> float:
        if self.options.max_range is not None:
            return self.options.max_range
        for key in ("robot_front_laser_max", "laser_front_laser_max_range"):
            if key in self.params:
                try:
                    return _finite(self.params[key])
                except ValueError:
                    pass
        return self.options.default_max_range

    def _fov_and_step(self, n: int) -> tuple[float, float]:
        fov_deg = self.options.fov_deg
        if fov_deg is None:
            try:
                fov_deg = _finite(self.params.get("laser_front_laser_fov", "180"))
            except ValueError:
                fov_deg = 180.0
        fov = math.radians(fov_deg)
        step = fov / (n - 1) if n > 1 else 0.0
        if "laser_front_laser_resolution" in self.params and self.options.fov_deg is None:
            try:
                step = math.radians(_finite(self.params["laser_front_laser_resolution"]))
            except ValueError:
                pass
        return fov, step

    def _laser(self, parts: list[str]) -> LaserRecord:
        n = int(parts[1])
        if n < 1 or len(parts) != 2 + n + 6 + 3:
            raise ValueError(f"FLASER with n={n} has {len(parts)} fields")
        r = np.array([float(v) for v in parts[2 : 2 + n]], dtype=np.float64)
        if not np.all(np.isfinite(r)):
            raise ValueError("non-finite range")
        tail = parts[2 + n :]
        pose = (_finite(tail[0]), _finite(tail[1]), _finite(tail[2]))
        odom = (_finite(tail[3]), _finite(tail[4]), _finite(tail[5]))
        stamp, host, logger = seconds_to_ns(tail[6]), tail[7], seconds_to_ns(tail[8])
        no_return = r >= self._max_range()
        for top in self.options.sick_code_tops:
            unit = 0.01 if top > 40.0 else 0.001  # the 80 m mode counts cm, the others mm
            no_return |= (r >= top - (SICK_CODE_BAND + 0.5) * unit) & (r <= top + 0.5 * unit)
        self.counts["no_return"] += int(no_return.sum())
        ranges = np.where(no_return, np.inf, r).astype(np.float32)
        fov, step = self._fov_and_step(n)
        return LaserRecord(ranges, -0.5 * fov, step, pose, odom, stamp, logger, host)

    def _odom(self, parts: list[str]) -> OdomRecord:
        if len(parts) != 10:
            raise ValueError(f"ODOM has {len(parts)} fields, expected 10")
        v = [_finite(p) for p in parts[1:7]]
        return OdomRecord(*v, stamp_ns=seconds_to_ns(parts[7]), logger_stamp_ns=seconds_to_ns(parts[9]),
                          host=parts[8])


def parse_carmen(source: Union[str, os.PathLike, IO], options: CarmenOptions = CarmenOptions()) -> CarmenReader:
    """Records of a CARMEN log (path, binary or text file; gzip detected by its magic bytes)."""
    return CarmenReader(source, options)
