"""YDLIDAR point packets: the vendor's checksum example, angles, correction, streaming parser."""
import math

import numpy as np
import pytest

from antnav.services.common.protocols import ydlidar as yd
from antnav.services.common.protocols.errors import LidarChecksumError, LidarProtocolError

VENDOR_EXAMPLE = bytes.fromhex("aa55010153ae53aeab540000")


def test_vendor_example_checksum():
    pkt = yd.decode_packet(VENDOR_EXAMPLE)
    assert pkt.checksum() == 0x54AB
    assert pkt.start_of_scan and len(pkt.samples) == 1
    # FSA 0xAE53: (0xAE53 >> 1) / 64 = 22313 / 64 degrees.
    ang, dist = yd.packet_angles_distances(pkt)
    assert ang[0] == pytest.approx(22313 / 64) and dist[0] == 0.0
    assert yd.encode_packet(0x01, 0xAE53, 0xAE53, [0]) == VENDOR_EXAMPLE
    broken = bytearray(VENDOR_EXAMPLE)
    broken[10] = 0x04
    with pytest.raises(LidarChecksumError):
        yd.decode_packet(bytes(broken))


def test_angle_correction_formula():
    # d = 155.3 mm: no correction; d = 1000 mm: atan(21.8 * (155.3 - 1000) / 155300).
    assert yd.angle_correction_deg(np.array([155.3]))[0] == pytest.approx(0.0, abs=1e-12)
    expect = math.degrees(math.atan(21.8 * (155.3 - 1000.0) / (155.3 * 1000.0)))
    assert yd.angle_correction_deg(np.array([1000.0]))[0] == pytest.approx(expect)
    assert expect == pytest.approx(-6.762, abs=1e-3)  # atan(-0.118574) = -0.118026 rad
    assert yd.angle_correction_deg(np.array([0.0]))[0] == 0.0


def test_packet_interpolation_across_zero():
    # 350 -> 10 degrees over 5 samples: 5-degree steps through 0.
    q2 = [4000] * 5
    raw = yd.encode_packet(0, yd.angle_word(350.0), yd.angle_word(10.0), q2)
    ang, dist = yd.packet_angles_distances(yd.decode_packet(raw), correct=False)
    np.testing.assert_allclose(ang, [350, 355, 0, 5, 10])
    np.testing.assert_allclose(dist, 1000.0)
    corrected, _ = yd.packet_angles_distances(yd.decode_packet(raw), correct=True)
    np.testing.assert_allclose(np.mod(corrected - ang + 180, 360) - 180, yd.angle_correction_deg(dist))


def test_parser_revolutions_resync_and_checksum_errors():
    n = 200
    ang = np.arange(n) * 360.0 / n
    dist = 300.0 + 5.0 * np.arange(n)
    rev = yd.encode_revolution(ang, dist, samples_per_packet=40)
    data = rev * 3
    # Garbage and a corrupted packet inside the second revolution.
    pkt_len = 10 + 2 * 40
    start2 = len(rev) + 12  # past the start packet
    bad = bytearray(data)
    bad[start2 + pkt_len + 15] ^= 0xFF
    dirty = bytes(bad[:start2]) + b"\x00\xaa\x13" + bytes(bad[start2:])
    p = yd.PacketParser(correct_angles=False)
    out = []
    for k in range(0, len(dirty), 37):
        out += p.feed(dirty[k:k + 37], k)
    assert len(out) == 2
    assert p.counters["checksum_errors"] == 1 and p.counters["bytes_discarded"] >= 3
    np.testing.assert_allclose(out[0].angle_deg, ang, atol=1 / 64)
    np.testing.assert_allclose(out[0].distance_mm, dist, atol=0.25)
    assert len(out[1].angle_deg) == n - 40  # the corrupted packet is dropped, nothing else


def test_three_byte_samples_hand_computed():
    """Two samples with intensity: quality byte, then the word (whole mm << 2 | intensity >> 8).

    1000 mm at intensity 0x2A5 (677): word 1000 << 2 | 2 = 0x0FA2, quality 0xA5. 0 mm (no return)
    at 0: word 0, quality 0. CS = 0x55AA ^ FSA ^ (LSN << 8 | CT) ^ LSA ^ 0x00A5 ^ 0x0FA2 ^ 0 ^ 0,
    as the vendor SDK's checksum takes each quality byte as a word of its own.
    """
    fsa, lsa = yd.angle_word(90.0), yd.angle_word(91.0)
    raw = yd.encode_packet(0x0E, fsa, lsa, [0x0FA2, 0], quality=[0xA5, 0])
    assert raw[10:] == bytes([0xA5, 0xA2, 0x0F, 0x00, 0x00, 0x00])
    cs = 0x55AA ^ fsa ^ (2 << 8 | 0x0E) ^ lsa ^ 0x00A5 ^ 0x0FA2
    assert raw[8:10] == cs.to_bytes(2, "little")
    pkt = yd.decode_packet(raw, intensity=True)
    np.testing.assert_array_equal(pkt.distance_mm, [1000.0, 0.0])
    np.testing.assert_array_equal(pkt.intensity, [677.0, 0.0])
    with pytest.raises(LidarProtocolError):  # three-byte samples read as two-byte ones: the lengths disagree
        yd.decode_packet(raw)
    broken = bytearray(raw)
    broken[10] ^= 0x01  # a quality bit: covered by the checksum
    with pytest.raises(LidarChecksumError):
        yd.decode_packet(bytes(broken), intensity=True)


def test_parser_with_intensity():
    n = 120
    ang = np.arange(n) * 360.0 / n
    dist = 300.0 + 7.0 * np.arange(n)
    level = (np.arange(n) * 8) % 1024
    rev = yd.encode_revolution(ang, dist, samples_per_packet=30, intensity=level)
    p = yd.PacketParser(correct_angles=False, intensity=True)
    out = p.feed(b"\x13" + rev * 3, 0)
    assert len(out) == 2 and p.counters["checksum_errors"] == 0
    np.testing.assert_allclose(out[0].angle_deg, ang, atol=1 / 64)
    np.testing.assert_array_equal(out[0].distance_mm, np.rint(dist))  # whole mm
    np.testing.assert_array_equal(out[1].intensity, level)
    plain = yd.PacketParser(correct_angles=False)  # told the wrong layout: nothing passes
    assert plain.feed(rev * 3, 0) == [] and plain.counters["revolutions"] == 0
