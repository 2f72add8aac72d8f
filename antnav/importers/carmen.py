"""CARMEN log reader: FLASER, RLASER, ROBOTLASER1 and ODOM records, plain or gzip-compressed.

Pure (no transport imports). Line formats (one record per line, fields separated by
white space)::

    FLASER n r1 .. rn  x y theta  odom_x odom_y odom_theta  ipc_timestamp host logger_timestamp
    RLASER (the same, for the rear laser)
    ROBOTLASER1 laser_type start_angle fov resolution max_range accuracy remission_mode
                n r1 .. rn  m rem1 .. remm  laser_x laser_y laser_theta  robot_x robot_y robot_theta
                tv rv forward_safety side_safety turn_axis  ipc_timestamp host logger_timestamp
    ODOM   x y theta  tv rv accel  ipc_timestamp host logger_timestamp
    PARAM  name value ...

Choices, documented in docs/devices.md:

* Beam angles: FLASER and RLASER carry no angles. CARMEN lasers (SICK LMS) cover a field of
  view centred forward, counter-clockwise from -fov/2 to +fov/2 *inclusive*, so the spacing is
  ``fov / (n - 1)``: 181 beams over 180 degrees are the SICK's 1-degree mode (361 beams its
  0.5-degree mode); ``fov / n`` fits no SICK mode. The field of view is 180 degrees unless a
  ``PARAM laser_front_laser_fov`` (``laser_rear_laser_fov``) says otherwise, and ``PARAM
  laser_front_laser_resolution`` overrides the spacing. The rear laser looks backwards: its
  angles are turned by pi. ROBOTLASER1 states its start angle and resolution.
* No return: a range ``>= max_range`` is ``inf``. ``max_range`` is the option if given, else
  the record's own (ROBOTLASER1), else ``PARAM robot_front_laser_max`` /
  ``laser_front_laser_max_range``, else ``default_max_range`` (50 m). Besides, SICK scanners
  report errors and overflow as the top few codes of their range (the log ``orebro-corrected``
  has 968 readings of 32.759 to 32.767 m, the 15-bit mm mode's 32767 and just below, and none
  between 32.63 and 32.759 m). Readings within 8 units (mm, or cm for the 80 m mode) below a top
  in ``sick_code_tops`` (default 32.767 m and 81.91 m) are no return as well. The 8 m mode's top
  (8.191 m) is not in the default: that log also holds real readings at 8.183 to 8.196 m; add
  it for a log recorded in the 8 m mode.
* Time: each record keeps both of its timestamps, exactly (``Decimal``; ``1.13486e+09`` and
  plain decimals alike): ``ipc_ns`` and ``logger_ns`` (0 where the log has 0). Which of them a
  recording uses is decided for the whole log by the importer (``antnav.importers.cli``).

Malformed lines (a wrong field count, a non-number) are counted, with the first few line
numbers, and skipped; lines of other types (NEFF, TRUEPOS, RAWLASER, comments) are counted by
type as skipped. A file that cannot be read raises :class:`CarmenReadError`; one that holds no
CARMEN record at all, :class:`CarmenFormatError`.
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
RECORD_TYPES = ("FLASER", "RLASER", "ROBOTLASER1", "ODOM")
SICK_CODE_BAND = 8  # units (mm or cm) below a SICK mode's top value that carry codes


class ImporterError(Exception):
    """Base of the importers' errors."""


class CarmenReadError(ImporterError):
    """The log cannot be opened or read (missing, permissions, corrupt compression)."""


class CarmenFormatError(ImporterError):
    """The file reads, but is not a CARMEN log (no line of any CARMEN record type)."""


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
    """One FLASER, RLASER or ROBOTLASER1 line; angles are in the robot frame (CCW from +x)."""

    laser: str  # "front" (FLASER, ROBOTLASER1) or "rear" (RLASER)
    ranges: np.ndarray  # float32 m, inf = no return
    angle_min: float  # rad, CCW from the robot's +x
    angle_increment: float  # rad
    max_range: float  # m: the no-return threshold that was applied
    pose: tuple[float, float, float]  # laser pose (x, y, theta) as logged (corrected)
    odom_pose: tuple[float, float, float]  # the robot's odometry pose (x, y, theta)
    ipc_ns: int
    logger_ns: int
    host: str
    line: int  # line number in the file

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
    ipc_ns: int
    logger_ns: int
    host: str
    line: int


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
        self.counts = dict.fromkeys(RECORD_TYPES + ("PARAM", "skipped", "malformed", "no_return"), 0)
        self.skipped_types: dict[str, int] = {}  # line type -> count, for lines that are no record antnav reads
        self.malformed_lines: list[int] = []  # the first line numbers of malformed records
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
        for number, line in enumerate(self._lines(), 1):
            parts = line.split()
            if not parts:
                continue
            kind = parts[0]
            try:
                if kind in ("FLASER", "RLASER"):
                    rec = self._laser(parts, number)
                elif kind == "ROBOTLASER1":
                    rec = self._robotlaser(parts, number)
                elif kind == "ODOM":
                    rec = self._odom(parts, number)
                elif kind == "PARAM" and len(parts) >= 3:
                    self.params[parts[1]] = parts[2]
                    self.counts["PARAM"] += 1
                    continue
                else:
                    self.counts["skipped"] += 1
                    self.skipped_types[kind] = self.skipped_types.get(kind, 0) + 1
                    continue
            except (ValueError, IndexError):
                self.counts["malformed"] += 1
                if len(self.malformed_lines) < 10:
                    self.malformed_lines.append(number)
                continue
            self.counts[kind] += 1
            yield rec
        if not any(self.counts[k] for k in RECORD_TYPES + ("PARAM",)):
            seen = ", ".join(sorted(self.skipped_types)[:5]) or "nothing"
            raise CarmenFormatError(
                f"not a CARMEN log: no {', '.join(RECORD_TYPES)} or PARAM line (its lines start with {seen})")

    # -- record types -----------------------------------------------------------------
    def _max_range(self, laser: str, own: float | None = None) -> float:
        if self.options.max_range is not None:
            return self.options.max_range
        if own is not None and own > 0:
            return own
        for key in (f"robot_{laser}_laser_max", f"laser_{laser}_laser_max_range"):
            if key in self.params:
                try:
                    return _finite(self.params[key])
                except ValueError:
                    pass
        return self.options.default_max_range

    def _fov_and_step(self, n: int, laser: str) -> tuple[float, float]:
        fov_deg = self.options.fov_deg
        if fov_deg is None:
            try:
                fov_deg = _finite(self.params.get(f"laser_{laser}_laser_fov", "180"))
            except ValueError:
                fov_deg = 180.0
        fov = math.radians(fov_deg)
        step = fov / (n - 1) if n > 1 else 0.0
        if f"laser_{laser}_laser_resolution" in self.params and self.options.fov_deg is None:
            try:
                step = math.radians(_finite(self.params[f"laser_{laser}_laser_resolution"]))
            except ValueError:
                pass
        return fov, step

    def _ranges(self, values: list[str], max_range: float) -> np.ndarray:
        r = np.array([float(v) for v in values], dtype=np.float64)
        if not np.all(np.isfinite(r)):
            raise ValueError("non-finite range")
        no_return = r >= max_range
        for top in self.options.sick_code_tops:
            unit = 0.01 if top > 40.0 else 0.001  # the 80 m mode counts cm, the others mm
            no_return |= (r >= top - (SICK_CODE_BAND + 0.5) * unit) & (r <= top + 0.5 * unit)
        self.counts["no_return"] += int(no_return.sum())
        return np.where(no_return, np.inf, r).astype(np.float32)

    def _laser(self, parts: list[str], line: int) -> LaserRecord:
        n = int(parts[1])
        if n < 1 or len(parts) != 2 + n + 6 + 3:
            raise ValueError(f"{parts[0]} with n={n} has {len(parts)} fields")
        laser = "front" if parts[0] == "FLASER" else "rear"
        max_range = self._max_range(laser)
        ranges = self._ranges(parts[2:2 + n], max_range)
        tail = parts[2 + n:]
        pose = (_finite(tail[0]), _finite(tail[1]), _finite(tail[2]))
        odom = (_finite(tail[3]), _finite(tail[4]), _finite(tail[5]))
        fov, step = self._fov_and_step(n, laser)
        start = -0.5 * fov if laser == "front" else math.pi - 0.5 * fov  # the rear laser looks backwards
        return LaserRecord(laser, ranges, start, step, max_range, pose, odom, seconds_to_ns(tail[6]),
                           seconds_to_ns(tail[8]), tail[7], line)

    def _robotlaser(self, parts: list[str], line: int) -> LaserRecord:
        start, fov, step, own_max = (_finite(v) for v in parts[2:6])
        n = int(parts[8])
        m = int(parts[9 + n])
        if n < 1 or m < 0 or len(parts) != 9 + n + 1 + m + 14:
            raise ValueError(f"ROBOTLASER1 with {n} readings and {m} remissions has {len(parts)} fields")
        if not (step > 0 and fov > 0):
            raise ValueError(f"ROBOTLASER1 with fov {fov} and resolution {step}")
        max_range = self._max_range("front", own_max)
        ranges = self._ranges(parts[9:9 + n], max_range)
        tail = parts[10 + n + m:]
        pose = (_finite(tail[0]), _finite(tail[1]), _finite(tail[2]))
        robot = (_finite(tail[3]), _finite(tail[4]), _finite(tail[5]))
        return LaserRecord("front", ranges, start, step, max_range, pose, robot, seconds_to_ns(tail[11]),
                           seconds_to_ns(tail[13]), tail[12], line)

    def _odom(self, parts: list[str], line: int) -> OdomRecord:
        if len(parts) != 10:
            raise ValueError(f"ODOM has {len(parts)} fields, expected 10")
        v = [_finite(p) for p in parts[1:7]]
        return OdomRecord(*v, ipc_ns=seconds_to_ns(parts[7]), logger_ns=seconds_to_ns(parts[9]), host=parts[8],
                          line=line)


def parse_carmen(source: Union[str, os.PathLike, IO], options: CarmenOptions = CarmenOptions()) -> CarmenReader:
    """Records of a CARMEN log (path, binary or text file; gzip detected by its magic bytes)."""
    return CarmenReader(source, options)
