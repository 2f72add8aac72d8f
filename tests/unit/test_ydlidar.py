"""YDLIDAR point packets: the vendor's checksum example, angles, correction, streaming parser."""
import math

import numpy as np
import pytest

from services.lidar import ydlidar as yd
from services.lidar.backends import LidarChecksumError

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
