"""EAI YDLIDAR (X4, G4, X2 ...) serial protocol: point packets, checksum, angle correction.

Pure codec and streaming parser; the backend is :mod:`antnav.services.lidar.ydlidar_backend`.

Point packet, little-endian words::

    AA 55 | CT | LSN | FSA (u16) | LSA (u16) | CS (u16) | LSN samples (u16 each)

``CT`` bit 0 marks the packet that starts a new scan (``CT >> 1`` is the scan
frequency in 0.1 Hz); ``LSN`` is the sample count; first and last angle are
``(FSA >> 1) / 64`` and ``(LSA >> 1) / 64`` degrees, growing clockwise, the samples
spread evenly between them; a sample's distance is ``value / 4`` mm (0 = no
return) and its angle is corrected by ``atan(21.8 * (155.3 - d) / (155.3 * d))``
(degrees, ``d`` in mm; 0 when ``d = 0``) for the triangulation geometry. ``CS`` is
the 16-bit XOR of the header word, FSA, every sample, the word ``LSN << 8 | CT``
and LSA.

Models that report intensity send 3-byte samples instead (the vendor SDK's ``intensity``
setting): a quality byte, then the u16 word whose bits 15..2 are the distance in whole mm and
bits 1..0 the intensity's high bits, so intensity = ``(word & 3) << 8 | quality`` (0..1023).
The checksum then takes each quality byte as a word of its own (zero high byte) as well as
each distance word. A parser is told which layout to expect: the two cannot be told apart
from the bytes alone.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from antnav.services.common.protocols.errors import LidarChecksumError, LidarProtocolError

HEADER = 0x55AA  # bytes AA 55 as a little-endian word
HEADER_BYTES = b"\xaa\x55"
HEADER_LEN = 10
CT_START = 0x01

CMD_SCAN = b"\xa5\x60"
CMD_STOP = b"\xa5\x65"
CMD_FORCE_STOP = b"\xa5\x00"
CMD_RESET = b"\xa5\x80"
CMD_DEVICE_INFO = b"\xa5\x90"
CMD_HEALTH = b"\xa5\x92"

SCAN_DESCRIPTOR = bytes.fromhex("a55a0500004081")
INFO_DESCRIPTOR = bytes.fromhex("a55a1400000004")
HEALTH_DESCRIPTOR = bytes.fromhex("a55a0300000006")

MAX_SAMPLES = 255  # LSN is one byte
SAMPLE_BYTES = {False: 2, True: 3}  # per sample, without and with intensity


@dataclass(frozen=True)
class PointPacket:
    """One decoded point packet in device units."""

    ct: int
    fsa: int  # raw word: angle q6 << 1 | check bit
    lsa: int
    samples: np.ndarray  # (LSN,) raw u16: distance q2 (mm * 4; with intensity, its low 2 bits are intensity)
    quality: np.ndarray | None = None  # (LSN,) the quality bytes of 3-byte samples, None for 2-byte ones

    @property
    def start_of_scan(self) -> bool:
        return bool(self.ct & CT_START)

    @property
    def scan_frequency_hz(self) -> float:
        return (self.ct >> 1) / 10.0

    def checksum(self) -> int:
        return packet_checksum(self.ct, len(self.samples), self.fsa, self.lsa, self.samples, self.quality)

    @property
    def distance_mm(self) -> np.ndarray:
        if self.quality is None:
            return self.samples / 4.0
        return (self.samples >> 2).astype(np.float64)  # whole mm above the intensity bits

    @property
    def intensity(self) -> np.ndarray:
        """0..1023 for 3-byte samples, zeros for 2-byte ones."""
        if self.quality is None:
            return np.zeros(len(self.samples))
        return (((self.samples & 0x3) << 8) | self.quality).astype(np.float64)


def packet_checksum(ct: int, lsn: int, fsa: int, lsa: int, samples, quality=None) -> int:
    cs = HEADER ^ fsa ^ ((lsn << 8) | ct) ^ lsa
    for s in samples:
        cs ^= int(s)
    for q in () if quality is None else quality:
        cs ^= int(q)
    return cs & 0xFFFF


def angle_word(angle_deg: float) -> int:
    """Degrees -> the FSA / LSA word (q6 angle shifted left, check bit set)."""
    return ((int(round(angle_deg * 64.0)) % (360 * 64)) << 1) | 1


def angle_correction_deg(distance_mm: np.ndarray) -> np.ndarray:
    """The triangulation correction added to each sample's interpolated angle (degrees)."""
    d = np.asarray(distance_mm, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.degrees(np.arctan(21.8 * (155.3 - d) / (155.3 * d)))
    return np.where(d > 0, corr, 0.0)


def encode_packet(ct: int, fsa: int, lsa: int, samples, corrupt_checksum: bool = False, quality=None) -> bytes:
    """Encode a packet from raw words (see :func:`angle_word`); samples are distance q2 words.
    ``quality``: one byte per sample, for the 3-byte samples of a model with intensity."""
    s = [int(v) for v in samples]
    if not 1 <= len(s) <= MAX_SAMPLES:
        raise ValueError(f"a packet holds 1..{MAX_SAMPLES} samples, got {len(s)}")
    if any(not 0 <= v <= 0xFFFF for v in s):
        raise ValueError("samples must be u16 words")
    q = None if quality is None else [int(v) for v in quality]
    if q is not None and (len(q) != len(s) or any(not 0 <= v <= 0xFF for v in q)):
        raise ValueError("quality must be one byte per sample")
    cs = packet_checksum(ct, len(s), fsa, lsa, s, q)
    if corrupt_checksum:
        cs ^= 0x0101
    head = struct.pack("<HBBHHH", HEADER, ct & 0xFF, len(s), fsa, lsa, cs)
    if q is None:
        return head + struct.pack(f"<{len(s)}H", *s)
    return head + b"".join(struct.pack("<BH", qv, sv) for qv, sv in zip(q, s))


_WITH_INTENSITY = np.dtype([("quality", "u1"), ("word", "<u2")])


def decode_packet(data: bytes, intensity: bool = False) -> PointPacket:
    """Decode one complete packet (3-byte samples with ``intensity``); :class:`LidarChecksumError`
    when CS does not match."""
    size = SAMPLE_BYTES[intensity]
    if len(data) < HEADER_LEN + size or data[:2] != HEADER_BYTES:
        raise LidarProtocolError(f"not a point packet: {bytes(data[:12]).hex(' ')}")
    _, ct, lsn, fsa, lsa, cs = struct.unpack_from("<HBBHHH", data)
    if len(data) != HEADER_LEN + size * lsn:
        raise LidarProtocolError(f"packet with LSN {lsn} must be {HEADER_LEN + size * lsn} bytes, got {len(data)}")
    if intensity:
        raw = np.frombuffer(bytes(data[HEADER_LEN:]), dtype=_WITH_INTENSITY)
        pkt = PointPacket(ct, fsa, lsa, raw["word"].astype(np.int64), raw["quality"].astype(np.int64))
    else:
        samples = np.frombuffer(bytes(data[HEADER_LEN:]), dtype="<u2").astype(np.int64)
        pkt = PointPacket(ct, fsa, lsa, samples)
    actual = pkt.checksum()
    if actual != cs:
        raise LidarChecksumError(f"point packet checksum 0x{cs:04X} != computed 0x{actual:04X}")
    return pkt


def packet_angles_distances(pkt: PointPacket, correct: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(clockwise degrees in [0, 360), distances mm) of a packet's samples."""
    first = (pkt.fsa >> 1) / 64.0
    last = (pkt.lsa >> 1) / 64.0
    n = len(pkt.samples)
    diff = last - first
    if diff < 0:
        diff += 360.0  # the packet straddles 0 degrees
    step = diff / (n - 1) if n > 1 else 0.0
    dist = pkt.distance_mm
    ang = first + step * np.arange(n)
    if correct:
        ang = ang + angle_correction_deg(dist)
    return np.mod(ang, 360.0), dist


def encode_revolution(
    angle_deg: np.ndarray, distance_mm: np.ndarray, samples_per_packet: int = 40, freq_hz: float = 7.0,
    intensity: np.ndarray | None = None,
) -> bytes:
    """Packets for one revolution: a one-sample start packet, then data packets.

    ``angle_deg`` are the sweep angles before the triangulation correction (the
    device's evenly spaced measurement instants), clockwise degrees; each data
    packet stores its first and last. The decoder adds the correction back.
    ``intensity`` (0..1023 per sample): 3-byte samples, the distance in whole mm.
    """
    a = np.asarray(angle_deg, dtype=np.float64)
    d = np.asarray(distance_mm, dtype=np.float64)
    if intensity is None:
        words = np.clip(np.rint(d * 4.0), 0, 0xFFFF).astype(np.int64)
        quality = None
    else:
        level = np.clip(np.rint(np.asarray(intensity, dtype=np.float64)), 0, 1023).astype(np.int64)
        words = (np.clip(np.rint(d), 0, 0x3FFF).astype(np.int64) << 2) | (level >> 8)
        quality = level & 0xFF
    ct_freq = (int(round(freq_hz * 10)) << 1) & 0xFE
    out = bytearray(encode_packet(ct_freq | CT_START, angle_word(a[0]), angle_word(a[0]), [0],
                                  quality=None if quality is None else [0]))
    for k in range(0, len(a), samples_per_packet):
        seg = slice(k, min(k + samples_per_packet, len(a)))
        out += encode_packet(ct_freq, angle_word(a[seg][0]), angle_word(a[seg][-1]), words[seg],
                             quality=None if quality is None else quality[seg])
    return bytes(out)


@dataclass
class _Acc:
    angles: list = field(default_factory=list)
    dists: list = field(default_factory=list)
    levels: list = field(default_factory=list)
    t_start_ns: int = 0
    t_end_ns: int = 0
    started: bool = False


@dataclass
class YdRevolution:
    angle_deg: np.ndarray  # clockwise, corrected
    distance_mm: np.ndarray
    t_start_ns: int
    t_end_ns: int
    intensity: np.ndarray  # 0..1023 with 3-byte samples, else zeros


class PacketParser:
    """Turns the point-packet byte stream into revolutions (bounded by start-of-scan packets).

    The start packet itself carries the zero-position sample, not a measurement, and
    is not part of the revolution. ``intensity``: the stream has 3-byte samples. Counters:
    ``bytes_discarded``, ``checksum_errors``, ``resyncs``, ``revolutions``.
    """

    def __init__(self, correct_angles: bool = True, intensity: bool = False) -> None:
        self.correct_angles = correct_angles
        self.intensity = intensity
        self._buf = bytearray()
        self._acc = _Acc()
        self._discarding = False
        self.counters = {"bytes_discarded": 0, "checksum_errors": 0, "resyncs": 0, "revolutions": 0}

    def reset(self) -> None:
        self._buf.clear()
        self._acc = _Acc()
        self._discarding = False

    def _discard(self) -> None:
        self.counters["bytes_discarded"] += 1
        if not self._discarding:
            self.counters["resyncs"] += 1
            self._discarding = True

    def feed(self, data: bytes, stamp_ns: int) -> list[YdRevolution]:
        self._buf += data
        buf = self._buf
        out: list[YdRevolution] = []
        i = 0
        while len(buf) - i >= HEADER_LEN:
            if buf[i] != 0xAA or buf[i + 1] != 0x55:
                self._discard()
                i += 1
                continue
            lsn = buf[i + 3]
            end = i + HEADER_LEN + SAMPLE_BYTES[self.intensity] * lsn
            if lsn == 0:
                self._discard()
                i += 1
                continue
            if end > len(buf):
                break
            try:
                pkt = decode_packet(bytes(buf[i:end]), self.intensity)
            except LidarChecksumError:
                self.counters["checksum_errors"] += 1
                self._discard()
                i += 1
                continue
            self._discarding = False
            i = end
            self._add(pkt, stamp_ns, out)
        del buf[:i]
        return out

    def _add(self, pkt: PointPacket, stamp: int, out: list) -> None:
        acc = self._acc
        if pkt.start_of_scan:
            if acc.started and acc.angles:
                self.counters["revolutions"] += 1
                out.append(YdRevolution(np.concatenate(acc.angles), np.concatenate(acc.dists), acc.t_start_ns,
                                        acc.t_end_ns, np.concatenate(acc.levels)))
            self._acc = _Acc(started=True, t_start_ns=stamp, t_end_ns=stamp)
            return
        if not acc.started:
            return
        ang, dist = packet_angles_distances(pkt, self.correct_angles)
        if not acc.angles:
            acc.t_start_ns = stamp
        acc.angles.append(ang)
        acc.dists.append(dist)
        acc.levels.append(pkt.intensity)
        acc.t_end_ns = stamp
