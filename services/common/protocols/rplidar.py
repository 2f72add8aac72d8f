"""Slamtec RPLIDAR serial protocol: requests, responses, measurement nodes, express, dense and ultra capsules.

Pure codec (both directions, so the emulator in ``antnav.services.sim.emulators`` speaks it with
the same definitions) and a streaming parser that turns arbitrary byte chunks into
complete revolutions. Facts: /work/shared/PROTOCOLS.md and Slamtec's public
protocol description and SDK; see docs/devices.md.

Device angles are degrees growing clockwise seen from above, distances millimetres
(0 = no measurement). Conversion to the project's CCW radians and metres happens in
:func:`antnav.services.lidar.backends.raw_scan_from_device`.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from antnav.services.common.protocols.errors import LidarChecksumError, LidarProtocolError

SYNC_BYTE = 0xA5
SYNC_BYTE2 = 0x5A
CMDFLAG_HAS_PAYLOAD = 0x80

CMD_STOP = 0x25
CMD_SCAN = 0x20
CMD_FORCE_SCAN = 0x21
CMD_RESET = 0x40
CMD_GET_INFO = 0x50
CMD_GET_HEALTH = 0x52
CMD_GET_SAMPLERATE = 0x59
CMD_EXPRESS_SCAN = 0x82
CMD_SET_MOTOR_PWM = 0xF0

RESP_INFO = 0x04
RESP_HEALTH = 0x06
RESP_MEASUREMENT = 0x81
RESP_CAPSULE = 0x82
RESP_ULTRA_CAPSULE = 0x84
RESP_DENSE_CAPSULE = 0x85
RESP_SAMPLERATE = 0x15

SEND_MODE_SINGLE = 0
SEND_MODE_STREAM = 1

DESCRIPTOR_LEN = 7
INFO_LEN = 20
HEALTH_LEN = 3
NODE_LEN = 5
CAPSULE_LEN = 84
CABINS_PER_CAPSULE = 16
SAMPLES_PER_CAPSULE = 2 * CABINS_PER_CAPSULE
SAMPLES_PER_DENSE_CAPSULE = 40  # a dense capsule: 40 u16 distances, no angle offsets
ULTRA_CAPSULE_LEN = 132  # 4 header bytes and 32 ultra cabins of a u32 each
ULTRA_CABINS = 32
SAMPLES_PER_ULTRA_CAPSULE = 3 * ULTRA_CABINS

HEALTH_OK = 0
HEALTH_WARNING = 1
HEALTH_ERROR = 2

FULL_CIRCLE_Q6 = 360 << 6
MAX_DISTANCE_MM_STANDARD = 0xFFFF / 4.0  # u16 in q2
MAX_DISTANCE_MM_EXPRESS = (1 << 14) - 1  # 14 bits of whole millimetres
MAX_DISTANCE_MM_DENSE = 0xFFFF  # a u16 of whole millimetres


# --------------------------------------------------------------------------- requests


def encode_request(cmd: int, payload: bytes = b"") -> bytes:
    """``A5 cmd`` and, when ``cmd & 0x80``, ``size payload checksum`` (XOR of all bytes before it)."""
    if not 0 <= cmd <= 0xFF:
        raise ValueError(f"command byte out of range: {cmd}")
    if cmd & CMDFLAG_HAS_PAYLOAD:
        if len(payload) > 0xFF:
            raise ValueError(f"payload too long: {len(payload)} bytes")
        body = bytes([SYNC_BYTE, cmd, len(payload)]) + bytes(payload)
        checksum = 0
        for b in body:
            checksum ^= b
        return body + bytes([checksum])
    if payload:
        raise ValueError(f"command 0x{cmd:02X} carries no payload (bit 7 clear)")
    return bytes([SYNC_BYTE, cmd])


def express_scan_request(mode: int = 0) -> bytes:
    """Express scan: payload mode u8, flags u16, param u16 (all zero for the legacy capsule mode)."""
    return encode_request(CMD_EXPRESS_SCAN, struct.pack("<BHH", mode, 0, 0))


def motor_pwm_request(pwm: int) -> bytes:
    """Set the accessory-board motor PWM (A2/A3); 0 stops the motor."""
    if not 0 <= pwm <= 1023:
        raise ValueError(f"motor PWM must be in 0..1023, got {pwm}")
    return encode_request(CMD_SET_MOTOR_PWM, struct.pack("<H", pwm))


class RequestParser:
    """Splits the host-to-device byte stream into ``(cmd, payload)`` requests (the emulator's side).

    Bytes before a sync byte are skipped and counted; a request with payload whose
    checksum fails is dropped and counted, as the firmware ignores it.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bytes_discarded = 0
        self.checksum_errors = 0

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf += data
        out: list[tuple[int, bytes]] = []
        buf = self._buf
        i = 0
        while i < len(buf):
            if buf[i] != SYNC_BYTE:
                i += 1
                self.bytes_discarded += 1
                continue
            if i + 2 > len(buf):
                break
            cmd = buf[i + 1]
            if not cmd & CMDFLAG_HAS_PAYLOAD:
                out.append((cmd, b""))
                i += 2
                continue
            if i + 3 > len(buf):
                break
            size = buf[i + 2]
            end = i + 3 + size + 1
            if end > len(buf):
                break
            checksum = 0
            for b in buf[i : end - 1]:
                checksum ^= b
            if checksum != buf[end - 1]:
                self.checksum_errors += 1
                i += 1
                continue
            out.append((cmd, bytes(buf[i + 3 : end - 1])))
            i = end
        del buf[:i]
        return out


# --------------------------------------------------------------------------- responses


@dataclass(frozen=True)
class Descriptor:
    """The 7-byte header before every response: payload length, send mode, data type."""

    length: int
    send_mode: int
    data_type: int

    def __post_init__(self) -> None:
        if not 0 <= self.length < (1 << 30):
            raise ValueError(f"descriptor length out of range: {self.length}")
        if not 0 <= self.send_mode <= 3:
            raise ValueError(f"descriptor send mode out of range: {self.send_mode}")

    def encode(self) -> bytes:
        word = (self.length & 0x3FFFFFFF) | (self.send_mode << 30)
        return struct.pack("<BBIB", SYNC_BYTE, SYNC_BYTE2, word, self.data_type)

    @classmethod
    def decode(cls, data: bytes) -> "Descriptor":
        if len(data) != DESCRIPTOR_LEN or data[0] != SYNC_BYTE or data[1] != SYNC_BYTE2:
            raise LidarProtocolError(f"not a response descriptor: {bytes(data).hex(' ')}")
        _, _, word, dtype = struct.unpack("<BBIB", data)
        return cls(length=word & 0x3FFFFFFF, send_mode=word >> 30, data_type=dtype)


SCAN_DESCRIPTOR = Descriptor(NODE_LEN, SEND_MODE_STREAM, RESP_MEASUREMENT)
EXPRESS_DESCRIPTOR = Descriptor(CAPSULE_LEN, SEND_MODE_STREAM, RESP_CAPSULE)
DENSE_DESCRIPTOR = Descriptor(CAPSULE_LEN, SEND_MODE_STREAM, RESP_DENSE_CAPSULE)
ULTRA_DESCRIPTOR = Descriptor(ULTRA_CAPSULE_LEN, SEND_MODE_STREAM, RESP_ULTRA_CAPSULE)
INFO_DESCRIPTOR = Descriptor(INFO_LEN, SEND_MODE_SINGLE, RESP_INFO)
HEALTH_DESCRIPTOR = Descriptor(HEALTH_LEN, SEND_MODE_SINGLE, RESP_HEALTH)


@dataclass(frozen=True)
class DeviceInfo:
    """Get-info payload: model, firmware (major.minor), hardware revision, 16-byte serial number."""

    model: int
    firmware_major: int
    firmware_minor: int
    hardware: int
    serial_number: bytes

    def __post_init__(self) -> None:
        if len(self.serial_number) != 16:
            raise ValueError(f"serial number must be 16 bytes, got {len(self.serial_number)}")

    def encode(self) -> bytes:
        firmware = (self.firmware_major << 8) | self.firmware_minor
        return struct.pack("<BHB", self.model, firmware, self.hardware) + self.serial_number

    @classmethod
    def decode(cls, data: bytes) -> "DeviceInfo":
        if len(data) != INFO_LEN:
            raise LidarProtocolError(f"info payload must be {INFO_LEN} bytes, got {len(data)}")
        model, firmware, hardware = struct.unpack("<BHB", data[:4])
        return cls(model, firmware >> 8, firmware & 0xFF, hardware, bytes(data[4:]))


@dataclass(frozen=True)
class Health:
    """Get-health payload: status (0 ok, 1 warning, 2 error) and the device's error code."""

    status: int
    error_code: int

    def encode(self) -> bytes:
        return struct.pack("<BH", self.status, self.error_code)

    @classmethod
    def decode(cls, data: bytes) -> "Health":
        if len(data) != HEALTH_LEN:
            raise LidarProtocolError(f"health payload must be {HEALTH_LEN} bytes, got {len(data)}")
        status, code = struct.unpack("<BH", data)
        return cls(status, code)


# --------------------------------------------------------------------------- standard nodes


def encode_node(start: bool, quality: int, angle_deg: float, distance_mm: float) -> bytes:
    """One standard measurement node (5 bytes); angle clockwise degrees, distance mm (0 = none)."""
    angle_q6 = int(round(angle_deg * 64.0)) % FULL_CIRCLE_Q6
    dist_q2 = int(round(distance_mm * 4.0))
    if not 0 <= dist_q2 <= 0xFFFF:
        raise ValueError(f"distance {distance_mm} mm does not fit the q2 u16 field")
    q = min(max(int(quality), 0), 63)
    # bit 0 = S, bit 1 = not S: the pair is the node's sync check.
    b0 = (q << 2) | (0b01 if start else 0b10)
    return struct.pack("<BHH", b0, (angle_q6 << 1) | 1, dist_q2)


def node_valid(b0: int, b1: int) -> bool:
    """The two check bits of a node: S differs from not-S, and the angle's check bit is set."""
    return ((b0 ^ (b0 >> 1)) & 1) == 1 and (b1 & 1) == 1


def decode_node(data: bytes) -> tuple[bool, int, int, int]:
    """``(start, quality, angle_q6, distance_q2)`` of a 5-byte node; raises on failed check bits."""
    if len(data) != NODE_LEN:
        raise LidarProtocolError(f"a node is {NODE_LEN} bytes, got {len(data)}")
    b0, angle_word, dist_q2 = struct.unpack("<BHH", data)
    if not node_valid(b0, data[1]):
        raise LidarProtocolError(f"node check bits fail: {bytes(data).hex(' ')}")
    return bool(b0 & 1), b0 >> 2, angle_word >> 1, dist_q2


# --------------------------------------------------------------------------- express capsules


@dataclass(frozen=True)
class Capsule:
    """A decoded capsule: start angle (q6, clockwise), new-scan flag, its samples (32 in an
    express capsule, 40 in a dense one, whose offsets are all zero)."""

    start_angle_q6: int
    new_scan: bool
    distance_mm: np.ndarray  # (n,) int, 0 = no measurement
    offset_q3: np.ndarray  # (n,) int, 0..63: angle compensation in 1/8 degree (subtracted)


def _xor(data) -> int:
    c = 0
    for b in data:
        c ^= b
    return c


def _whole_mm(distance_mm, n: int, max_mm: int, what: str) -> np.ndarray:
    """The ``n`` distances of a capsule rounded to whole mm, checked against the format's range."""
    d = np.asarray(distance_mm)
    if d.shape != (n,):
        raise ValueError(f"{what} holds {n} distances, got shape {d.shape}")
    dmm = np.rint(d).astype(np.int64)
    if np.any(dmm < 0) or np.any(dmm > max_mm):
        raise ValueError(f"the distances of {what} must be in 0..{max_mm} mm")
    return dmm


def _start_word(start_angle_deg: float, new_scan: bool) -> bytes:
    """A capsule's u16 start angle in q6, with bit 15 the new-scan flag."""
    start_q6 = int(round(start_angle_deg * 64.0)) % FULL_CIRCLE_Q6
    return struct.pack("<H", start_q6 | (0x8000 if new_scan else 0))


def encode_capsule(
    start_angle_deg: float,
    new_scan: bool,
    distance_mm: np.ndarray,
    offset_q3: np.ndarray | None = None,
) -> bytes:
    """One 84-byte express capsule.

    Layout: two sync/checksum bytes (``0xA | cs_lo``, ``0x5 | cs_hi``), u16 start
    angle q6 with bit 15 the new-scan flag, 16 cabins of ``u16 dist1, u16 dist2,
    u8 offsets``: each distance word holds whole mm in bits 15..2 and the high two
    bits of its 6-bit angle offset in bits 1..0; the offsets byte holds the low
    nibbles (sample 1 low, sample 2 high).
    """
    dmm = _whole_mm(distance_mm, SAMPLES_PER_CAPSULE, MAX_DISTANCE_MM_EXPRESS, "an express capsule")
    off = np.zeros(SAMPLES_PER_CAPSULE, np.int64) if offset_q3 is None else np.asarray(offset_q3, np.int64)
    if off.shape != (SAMPLES_PER_CAPSULE,) or np.any(off < 0) or np.any(off > 63):
        raise ValueError("express angle offsets must be 32 values in 0..63 (q3 degrees)")
    body = bytearray(_start_word(start_angle_deg, new_scan))
    for c in range(CABINS_PER_CAPSULE):
        o1, o2 = int(off[2 * c]), int(off[2 * c + 1])
        w1 = (int(dmm[2 * c]) << 2) | (o1 >> 4)
        w2 = (int(dmm[2 * c + 1]) << 2) | (o2 >> 4)
        body += struct.pack("<HHB", w1, w2, (o1 & 0xF) | ((o2 & 0xF) << 4))
    return _with_checksum(bytes(body))


def capsule_sync_ok(b0: int, b1: int) -> bool:
    return (b0 >> 4) == 0xA and (b1 >> 4) == 0x5


def _checked_capsule_body(data: bytes, what: str, length: int = CAPSULE_LEN) -> bytes:
    """Bytes 2.. of a capsule whose length, sync nibbles and XOR checksum hold."""
    if len(data) != length:
        raise LidarProtocolError(f"a {what} is {length} bytes, got {len(data)}")
    if not capsule_sync_ok(data[0], data[1]):
        raise LidarProtocolError(f"{what} sync nibbles wrong: {data[0]:02X} {data[1]:02X}")
    expected = (data[0] & 0xF) | ((data[1] & 0xF) << 4)
    actual = _xor(data[2:])
    if expected != actual:
        raise LidarChecksumError(f"{what} checksum 0x{expected:02X} != XOR 0x{actual:02X}")
    return bytes(data[2:])


def _with_checksum(body: bytes) -> bytes:
    cs = _xor(body)
    return bytes([0xA0 | (cs & 0xF), 0x50 | (cs >> 4)]) + bytes(body)


def encode_dense_capsule(start_angle_deg: float, new_scan: bool, distance_mm: np.ndarray) -> bytes:
    """One 84-byte dense capsule (answer type 0x85).

    Layout, as Slamtec's SDK reads it: the two sync/checksum bytes of an express capsule, u16
    start angle q6 with bit 15 the new-scan flag, then 40 u16 distances in whole mm. No angle
    offsets: the samples spread evenly up to the next capsule's start angle.
    """
    dmm = _whole_mm(distance_mm, SAMPLES_PER_DENSE_CAPSULE, MAX_DISTANCE_MM_DENSE, "a dense capsule")
    return _with_checksum(_start_word(start_angle_deg, new_scan) + dmm.astype("<u2").tobytes())


def decode_dense_capsule(data: bytes) -> Capsule:
    """Decode an 84-byte dense capsule; :class:`LidarChecksumError` when the XOR of bytes 2..83 fails."""
    body = _checked_capsule_body(data, "dense capsule")
    (start_word,) = struct.unpack_from("<H", body, 0)
    dist = np.frombuffer(body, dtype="<u2", offset=2).astype(np.int64)
    return Capsule(start_word & 0x7FFF, bool(start_word & 0x8000), dist,
                   np.zeros(SAMPLES_PER_DENSE_CAPSULE, np.int64))


def decode_capsule(data: bytes) -> Capsule:
    """Decode an 84-byte capsule; :class:`LidarChecksumError` when the XOR of bytes 2..83 fails."""
    body = _checked_capsule_body(data, "capsule")
    (start_word,) = struct.unpack_from("<H", body, 0)
    words = np.frombuffer(body[2:], dtype=np.uint8).reshape(CABINS_PER_CAPSULE, 5)
    w1 = words[:, 0].astype(np.int64) | (words[:, 1].astype(np.int64) << 8)
    w2 = words[:, 2].astype(np.int64) | (words[:, 3].astype(np.int64) << 8)
    ob = words[:, 4].astype(np.int64)
    dist = np.empty(SAMPLES_PER_CAPSULE, np.int64)
    off = np.empty(SAMPLES_PER_CAPSULE, np.int64)
    dist[0::2], dist[1::2] = w1 >> 2, w2 >> 2
    off[0::2] = (ob & 0xF) | ((w1 & 0x3) << 4)
    off[1::2] = (ob >> 4) | ((w2 & 0x3) << 4)
    return Capsule(start_word & 0x7FFF, bool(start_word & 0x8000), dist, off)


def capsule_angles_q16(prev: Capsule, cur: Capsule) -> tuple[np.ndarray, int]:
    """Raw (uncompensated, unwrapped) angles of ``prev``'s n samples in q16 degrees, and the step.

    As the SDK: the samples of a capsule spread evenly from its start angle to the
    next capsule's start angle (plus 360 when the next one has wrapped); the
    increment in q16 is the difference in q8 times 2^8 / n, in integers (exactly
    ``<< 3`` for the 32 samples of an express capsule, truncated for the 40 of a dense one).
    """
    n = len(prev.distance_mm)
    prev_q8 = prev.start_angle_q6 << 2
    cur_q8 = cur.start_angle_q6 << 2
    diff_q8 = cur_q8 - prev_q8
    if prev_q8 > cur_q8:
        diff_q8 += 360 << 8
    inc_q16 = (diff_q8 << 8) // n
    return (prev_q8 << 8) + inc_q16 * np.arange(n, dtype=np.int64), inc_q16


def capsule_to_nodes(prev: Capsule, cur: Capsule) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(angle_q6, distance_mm, start)`` of ``prev``'s samples, using ``cur`` for the interpolation.

    Each sample's angle is its interpolated raw angle minus its offset (q3 -> q16 is
    ``<< 13``), then q16 -> q6 (``>> 10``), wrapped into [0, 360). ``start`` marks
    the first sample at or past 0 degrees. (The SDK flags the sample just before the
    crossing; flagging the one after it makes every revolution begin at 0 degrees.)
    """
    raw, inc_q16 = capsule_angles_q16(prev, cur)
    angle_q6 = ((raw - (prev.offset_q3 << 13)) >> 10) % FULL_CIRCLE_Q6
    if inc_q16 > 0:
        start = (raw % (360 << 16)) < inc_q16
    else:
        start = np.zeros(len(raw), dtype=bool)
    return angle_q6, prev.distance_mm.copy(), start


# --------------------------------------------------------------------------- ultra capsules
# Answer type 0x84, as Slamtec's SDK reads it (`_ultraCapsuleToNormal`): after the sync/checksum
# bytes and the start angle, 32 cabins of one u32 each. A cabin holds three samples: bits 11..0
# the first distance in a variable-bit scale, bits 21..12 and 31..22 two signed 10-bit
# predictions of the second and third, relative to this cabin's and the next cabin's first
# distance (the next capsule's first cabin for the last). A prediction of -512 or 511 means no
# return. The 96 angles spread evenly up to the next capsule's start angle, and each is corrected
# by an offset that depends on its distance.

_VBS_SCALED_BASE = (3328, 1792, 1280, 512, 0)
_VBS_LEVEL = (4, 3, 2, 1, 0)
_VBS_TARGET_BASE = (1 << 14, 1 << 12, 1 << 11, 1 << 9, 0)
MAX_DISTANCE_MM_ULTRA = _VBS_TARGET_BASE[0] + ((0xFFF - _VBS_SCALED_BASE[0]) << _VBS_LEVEL[0])  # 28656


def varbitscale_decode(scaled: int) -> tuple[int, int]:
    """(distance mm, scale level) of a 12-bit scaled first distance, as the SDK."""
    for base, level, target in zip(_VBS_SCALED_BASE, _VBS_LEVEL, _VBS_TARGET_BASE):
        if scaled >= base:
            return target + ((scaled - base) << level), level
    return 0, 0


def varbitscale_encode(distance_mm: int) -> int:
    """The 12-bit scaled value whose decoding is the largest distance not above ``distance_mm``."""
    for base, level, target in zip(_VBS_SCALED_BASE, _VBS_LEVEL, _VBS_TARGET_BASE):
        if distance_mm >= target:
            return min(0xFFF, base + ((distance_mm - target) >> level))
    return 0


@dataclass(frozen=True)
class UltraCapsule:
    start_angle_q6: int
    new_scan: bool
    cabins: np.ndarray  # (32,) int: the u32 of each cabin


def decode_ultra_capsule(data: bytes) -> UltraCapsule:
    """Decode a 132-byte ultra capsule; :class:`LidarChecksumError` when the XOR of bytes 2.. fails."""
    body = _checked_capsule_body(data, "ultra capsule", ULTRA_CAPSULE_LEN)
    (start_word,) = struct.unpack_from("<H", body, 0)
    cabins = np.frombuffer(body, dtype="<u4", offset=2).astype(np.int64)
    return UltraCapsule(start_word & 0x7FFF, bool(start_word & 0x8000), cabins)


def _varbitscale_decode_all(scaled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`varbitscale_decode` of every element."""
    tiers = [scaled >= base for base in _VBS_SCALED_BASE[:-1]]
    level = np.select(tiers, _VBS_LEVEL[:-1], 0)
    base = np.select(tiers, _VBS_SCALED_BASE[:-1], 0)
    target = np.select(tiers, _VBS_TARGET_BASE[:-1], 0)
    return target + ((scaled - base) << level), level


def _signed10(value: np.ndarray) -> np.ndarray:
    return np.where(value & 0x200, value - 1024, value)


def ultra_distances_mm(prev: UltraCapsule, cur: UltraCapsule) -> np.ndarray:
    """The 96 distances of ``prev`` (mm, 0 = no return); ``cur`` gives the last cabin's neighbour."""
    words = prev.cabins
    nxt = np.concatenate([words[1:], cur.cabins[:1]])
    major, level1 = _varbitscale_decode_all(words & 0xFFF)
    major2, level2 = _varbitscale_decode_all(nxt & 0xFFF)
    borrow = (major == 0) & (major2 != 0)  # a first sample without return: the next base
    base1, level1 = np.where(borrow, major2, major), np.where(borrow, level2, level1)
    p1, p2 = _signed10((words >> 12) & 0x3FF), _signed10((words >> 22) & 0x3FF)
    d1 = np.where((p1 == -512) | (p1 == 511), 0, (p1 << level1) + base1)
    d2 = np.where((p2 == -512) | (p2 == 511), 0, (p2 << level2) + major2)
    out = np.stack([major, d1, d2], axis=1).reshape(-1)
    return np.maximum(out, 0)  # a prediction below its base would be a negative distance: none


def ultra_angle_offset_q16(distance_mm: np.ndarray) -> np.ndarray:
    """The SDK's distance-dependent angle correction of ultra samples, q16 degrees (subtracted):
    7.5 degrees below 50 mm, else 8 degrees less terms in k2 = 98361 // (mm * 4), in the SDK's
    integer steps and its two values of pi."""
    q2 = np.asarray(distance_mm, dtype=np.int64) * 4
    near = int(7.5 * 3.1415926535 * (1 << 16) / 180.0)
    k2 = 98361 // np.maximum(q2, 1)
    far = int(8 * 3.1415926535 * (1 << 16) / 180) - (k2 << 6) - (k2 * k2 * k2) // 98304
    rad_q16 = np.where(q2 >= 50 * 4, far, near)
    return np.trunc(rad_q16 * 180 / 3.14159265).astype(np.int64)


def ultra_to_nodes(prev: UltraCapsule, cur: UltraCapsule) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(angle_q6, distance_mm, start)`` of ``prev``'s 96 samples, as :func:`capsule_to_nodes`."""
    prev_q8, cur_q8 = prev.start_angle_q6 << 2, cur.start_angle_q6 << 2
    diff_q8 = cur_q8 - prev_q8
    if prev_q8 > cur_q8:
        diff_q8 += 360 << 8
    inc_q16 = (diff_q8 << 3) // 3  # (diff_q8 << 8) / 96
    raw = (prev_q8 << 8) + inc_q16 * np.arange(SAMPLES_PER_ULTRA_CAPSULE, dtype=np.int64)
    dist = ultra_distances_mm(prev, cur)
    angle_q6 = ((raw - ultra_angle_offset_q16(dist)) >> 10) % FULL_CIRCLE_Q6
    start = (raw % (360 << 16)) < inc_q16 if inc_q16 > 0 else np.zeros(len(raw), dtype=bool)
    return angle_q6, dist, start


def encode_ultra_capsules(start_angles_deg, new_scan: bool, distance_mm: np.ndarray,
                          next_first_mm: float) -> list[bytes]:
    """Ultra capsules for consecutive runs of 96 distances (for the emulator).

    Lossy, as the format is: each cabin's first distance is rounded down onto the variable-bit
    scale, the two others onto its level's step from their bases, and a prediction out of range
    becomes no return. ``next_first_mm``: the first distance after the last capsule (the last
    cabin's third sample is predicted from it). The decoder gets back exactly what
    :func:`ultra_distances_mm` computes from these bytes."""
    d = np.rint(np.asarray(distance_mm, dtype=np.float64)).astype(np.int64)
    starts = list(start_angles_deg)
    if d.shape != (SAMPLES_PER_ULTRA_CAPSULE * len(starts),):
        raise ValueError(f"need {SAMPLES_PER_ULTRA_CAPSULE} distances per start angle, got {d.shape}")
    if np.any(d < 0):
        raise ValueError("distances must be >= 0 mm")
    d = np.minimum(d, MAX_DISTANCE_MM_ULTRA)
    majors = [varbitscale_encode(int(v)) for v in d[0::3]]
    majors.append(varbitscale_encode(int(min(max(next_first_mm, 0), MAX_DISTANCE_MM_ULTRA))))

    def predict(value: int, base: int, level: int) -> int:
        if value <= 0:
            return 511  # no return
        p = (value - base) >> level
        return p & 0x3FF if -512 < p < 511 else 511

    out = []
    for c, start in enumerate(starts):
        body = bytearray(_start_word(start, new_scan and c == 0))
        for pos in range(ULTRA_CABINS):
            k = c * ULTRA_CABINS + pos
            major, level1 = varbitscale_decode(majors[k])
            major2, level2 = varbitscale_decode(majors[k + 1])
            base1 = major
            if not major and major2:  # as the decoder: a first sample without return borrows the next base
                base1, level1 = major2, level2
            p1 = predict(int(d[3 * k + 1]), base1, level1)
            p2 = predict(int(d[3 * k + 2]), major2, level2)
            body += struct.pack("<I", majors[k] | (p1 << 12) | (p2 << 22))
        out.append(_with_checksum(bytes(body)))
    return out


# --------------------------------------------------------------------------- streaming parser


@dataclass
class Revolution:
    """One revolution in device units, before conversion to a RawScan."""

    angle_deg: np.ndarray  # clockwise degrees in [0, 360)
    distance_mm: np.ndarray  # 0 = no measurement
    quality: np.ndarray
    t_start_ns: int
    t_end_ns: int


@dataclass
class _Accumulator:
    angle_q6: list = field(default_factory=list)
    dist_q2: list = field(default_factory=list)
    quality: list = field(default_factory=list)
    t_start_ns: int = 0
    t_end_ns: int = 0
    started: bool = False  # True once a start-of-scan sample opened this revolution


EXPRESS_QUALITY = 0x2F  # the SDK's fixed quality for express and dense samples with a distance
PARSER_MODES = ("standard", "express", "dense", "ultra")
# the answers a scan stream may restart with (skipped inside the stream)
_STREAM_DESCRIPTORS = tuple(
    d.encode() for d in (SCAN_DESCRIPTOR, EXPRESS_DESCRIPTOR, DENSE_DESCRIPTOR, ULTRA_DESCRIPTOR))
# per capsule mode: its length, its decoder, and its samples from a pair of capsules
_CAPSULE_MODES = {
    "express": (CAPSULE_LEN, decode_capsule, capsule_to_nodes),
    "dense": (CAPSULE_LEN, decode_dense_capsule, capsule_to_nodes),
    "ultra": (ULTRA_CAPSULE_LEN, decode_ultra_capsule, ultra_to_nodes),
}


class ScanParser:
    """Turns measurement bytes (after the scan's response descriptor) into revolutions.

    ``mode`` is ``"standard"`` (5-byte nodes), ``"express"`` (84-byte express capsules, answer
    type 0x82), ``"dense"`` (84-byte dense capsules, 0x85) or ``"ultra"`` (132-byte ultra
    capsules, 0x84).
    Feed it arbitrary chunks with the injected clock's stamp of their arrival;
    ``feed`` returns the revolutions completed by that chunk. Samples before the
    first start-of-scan flag are dropped (a partial revolution).

    Resynchronisation: a byte that cannot start a node or capsule is discarded and
    the search continues at the next byte; a capsule whose checksum fails is
    counted and its first byte discarded (its sync nibbles may have been a false
    match), and the interpolation chain restarts. A response descriptor found in
    the stream (the device restarted its scan) is skipped. Counters:
    ``bytes_discarded``, ``checksum_errors``, ``resyncs`` (runs of discarded bytes),
    ``revolutions``, ``descriptors_skipped``, ``false_starts`` (a start flag whose
    angle does not wrap around the previous sample's: ignored, since standard nodes
    have no checksum and a garbage byte can pass their two check bits).
    """

    def __init__(self, mode: str = "standard") -> None:
        self.mode = self._checked_mode(mode)
        self._buf = bytearray()
        self._acc = _Accumulator()
        self._prev_capsule: Capsule | None = None
        self._prev_stamp = 0
        self._discarding = False
        self.counters = {
            "bytes_discarded": 0,
            "checksum_errors": 0,
            "resyncs": 0,
            "revolutions": 0,
            "descriptors_skipped": 0,
            "false_starts": 0,
        }

    @staticmethod
    def _checked_mode(mode: str) -> str:
        if mode not in PARSER_MODES:
            raise ValueError(f"scan mode must be one of {PARSER_MODES}, got {mode!r}")
        return mode

    def reset(self, mode: str | None = None) -> None:
        """Forget buffered bytes and the partial revolution (after a reconnect or scan restart);
        ``mode``: parse what follows in that mode (the answer type the device announced)."""
        if mode is not None:
            self.mode = self._checked_mode(mode)
        self._buf.clear()
        self._acc = _Accumulator()
        self._prev_capsule = None
        self._discarding = False

    def _discard(self, n: int = 1) -> None:
        self.counters["bytes_discarded"] += n
        if not self._discarding:
            self.counters["resyncs"] += 1
            self._discarding = True

    def _is_descriptor(self, buf: bytearray, i: int) -> bool:
        return (
            buf[i] == SYNC_BYTE
            and buf[i + 1] == SYNC_BYTE2
            and bytes(buf[i : i + DESCRIPTOR_LEN]) in _STREAM_DESCRIPTORS
        )

    def _add(self, start: bool, angle_q6: int, dist_q2: int, quality: int, stamp: int, out: list) -> None:
        acc = self._acc
        if start and self.mode == "standard" and acc.started and acc.angle_q6 and angle_q6 >= acc.angle_q6[-1]:
            # A start flag without the sweep wrapping around: a garbage byte that passed
            # the check bits (standard nodes carry no checksum). Keep the revolution whole.
            # (A capsule's flags come from checksummed angles; an ultra sample's angle is
            # corrected by its own distance, so it need not wrap exactly where the sweep does.)
            self.counters["false_starts"] += 1
            start = False
        if start:
            if acc.started and acc.angle_q6:
                out.append(self._finish(acc))
            acc = self._acc = _Accumulator(started=True, t_start_ns=stamp)
        if not acc.started:
            return
        acc.angle_q6.append(angle_q6)
        acc.dist_q2.append(dist_q2)
        acc.quality.append(quality)
        acc.t_end_ns = stamp

    def _finish(self, acc: _Accumulator) -> Revolution:
        self.counters["revolutions"] += 1
        return Revolution(
            angle_deg=np.asarray(acc.angle_q6, dtype=np.float64) / 64.0,
            distance_mm=np.asarray(acc.dist_q2, dtype=np.float64) / 4.0,
            quality=np.asarray(acc.quality, dtype=np.float64),
            t_start_ns=acc.t_start_ns,
            t_end_ns=acc.t_end_ns,
        )

    def feed(self, data: bytes, stamp_ns: int) -> list[Revolution]:
        self._buf += data
        out: list[Revolution] = []
        if self.mode == "standard":
            self._feed_standard(stamp_ns, out)
        else:
            self._feed_capsules(stamp_ns, out)
        return out

    def _feed_standard(self, stamp: int, out: list) -> None:
        buf = self._buf
        n = len(buf)
        i = 0
        while n - i >= NODE_LEN:
            if buf[i] == SYNC_BYTE and buf[i + 1] == SYNC_BYTE2 and n - i < DESCRIPTOR_LEN:
                break  # maybe a descriptor cut by the chunk boundary: wait for the rest
            if n - i >= DESCRIPTOR_LEN and self._is_descriptor(buf, i):
                self.counters["descriptors_skipped"] += 1
                i += DESCRIPTOR_LEN
                continue
            b0 = buf[i]
            angle_word = buf[i + 1] | (buf[i + 2] << 8)
            if not node_valid(b0, buf[i + 1]) or (angle_word >> 1) >= FULL_CIRCLE_Q6:
                self._discard()
                i += 1
                continue
            self._discarding = False
            self._add(bool(b0 & 1), angle_word >> 1, buf[i + 3] | (buf[i + 4] << 8), b0 >> 2, stamp, out)
            i += NODE_LEN
        del buf[:i]

    def _feed_capsules(self, stamp: int, out: list) -> None:
        length, decode, to_nodes = _CAPSULE_MODES[self.mode]
        buf = self._buf
        n = len(buf)
        i = 0
        while n - i >= 2:
            if buf[i] == SYNC_BYTE and buf[i + 1] == SYNC_BYTE2 and n - i < DESCRIPTOR_LEN:
                break  # maybe a descriptor cut by the chunk boundary: wait for the rest
            if n - i >= DESCRIPTOR_LEN and self._is_descriptor(buf, i):
                self.counters["descriptors_skipped"] += 1
                self._prev_capsule = None
                i += DESCRIPTOR_LEN
                continue
            if not capsule_sync_ok(buf[i], buf[i + 1]):
                self._discard()
                i += 1
                continue
            if n - i < length:
                break
            try:
                cap = decode(bytes(buf[i : i + length]))
            except LidarChecksumError:
                self.counters["checksum_errors"] += 1
                self._prev_capsule = None
                self._discard()
                i += 1
                continue
            self._discarding = False
            i += length
            if cap.new_scan:
                # First capsule after the scan (re)started: nothing to pair it with.
                self._prev_capsule = None
                self._acc = _Accumulator()
            prev = self._prev_capsule
            if prev is not None:
                angle_q6, dist_mm, start = to_nodes(prev, cap)
                for k in range(len(dist_mm)):
                    d = int(dist_mm[k])
                    self._add(bool(start[k]), int(angle_q6[k]), d * 4, EXPRESS_QUALITY if d else 0,
                              self._prev_stamp, out)
            self._prev_capsule = cap
            self._prev_stamp = stamp
        del buf[:i]

