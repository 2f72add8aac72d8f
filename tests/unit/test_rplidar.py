"""RPLIDAR codec and streaming parser: hand-computed bytes, round trips, resynchronisation."""
import struct

import numpy as np
import pytest

from antnav.services.common.protocols import rplidar as rp
from antnav.services.lidar.backends import (
    LidarChecksumError,
    LidarProtocolError,
    RawScan,
    bin_uniform,
    raw_scan_from_device,
)


def test_requests_hand_computed():
    assert rp.encode_request(rp.CMD_STOP) == bytes.fromhex("a525")
    assert rp.encode_request(rp.CMD_SCAN) == bytes.fromhex("a520")
    # A5 ^ 82 ^ 05 ^ 0 ^ 0 ^ 0 ^ 0 ^ 0 = 0x22
    assert rp.express_scan_request() == bytes.fromhex("a582050000000000" "22")
    # 660 = 0x0294; A5 ^ F0 ^ 02 ^ 94 ^ 02 = 0xC1
    assert rp.motor_pwm_request(660) == bytes.fromhex("a5f0029402c1")
    with pytest.raises(ValueError):
        rp.encode_request(rp.CMD_STOP, b"\x01")


def test_request_parser_splits_and_checks():
    p = rp.RequestParser()
    stream = b"\x00\x11" + rp.encode_request(rp.CMD_GET_INFO) + rp.express_scan_request()
    bad = bytearray(rp.motor_pwm_request(500))
    bad[-1] ^= 0xFF
    reqs = p.feed(stream[:5]) + p.feed(stream[5:] + bytes(bad) + rp.encode_request(rp.CMD_STOP))
    assert [c for c, _ in reqs] == [rp.CMD_GET_INFO, rp.CMD_EXPRESS_SCAN, rp.CMD_STOP]
    assert reqs[1][1] == bytes(5)
    assert p.bytes_discarded >= 2 and p.checksum_errors == 1


def test_descriptors_match_the_protocol():
    assert rp.SCAN_DESCRIPTOR.encode() == bytes.fromhex("a55a0500004081")
    assert rp.EXPRESS_DESCRIPTOR.encode() == bytes.fromhex("a55a5400004082")
    assert rp.INFO_DESCRIPTOR.encode() == bytes.fromhex("a55a1400000004")
    d = rp.Descriptor.decode(bytes.fromhex("a55a0500004081"))
    assert (d.length, d.send_mode, d.data_type) == (5, 1, 0x81)
    with pytest.raises(LidarProtocolError):
        rp.Descriptor.decode(bytes.fromhex("a55b0500004081"))


def test_info_and_health_payloads():
    raw = bytes([0x18, 0x1D, 0x01, 0x07]) + bytes(range(16))
    info = rp.DeviceInfo.decode(raw)
    assert (info.model, info.firmware_major, info.firmware_minor, info.hardware) == (0x18, 1, 29, 7)
    assert info.encode() == raw
    h = rp.Health.decode(bytes([2, 0x34, 0x12]))
    assert (h.status, h.error_code) == (2, 0x1234)
    with pytest.raises(LidarProtocolError):
        rp.Health.decode(b"\x00\x00")


def test_standard_node_hand_computed():
    # quality 15, S: b0 = 15 << 2 | 0b01 = 0x3D; 90 deg = 5760 q6 -> (5760 << 1) | 1 = 0x2D01;
    # 1000 mm = 4000 q2 = 0x0FA0.
    node = rp.encode_node(True, 15, 90.0, 1000.0)
    assert node == bytes.fromhex("3d012da00f")
    assert rp.decode_node(node) == (True, 15, 5760, 4000)
    not_start = rp.encode_node(False, 15, 90.0, 1000.0)
    assert not_start[0] == (15 << 2) | 0b10
    with pytest.raises(LidarProtocolError):
        rp.decode_node(bytes.fromhex("3f012da00f"))  # S and not-S both set
    with pytest.raises(LidarProtocolError):
        rp.decode_node(bytes.fromhex("3d002da00f"))  # check bit clear


def test_capsule_round_trip_and_checksum():
    dist = np.arange(32) * 100 + 7
    off = (np.arange(32) * 5) % 64
    cap = rp.encode_capsule(123.5, True, dist, off)
    assert len(cap) == 84 and cap[0] >> 4 == 0xA and cap[1] >> 4 == 0x5
    dec = rp.decode_capsule(cap)
    assert dec.start_angle_q6 == round(123.5 * 64) and dec.new_scan
    np.testing.assert_array_equal(dec.distance_mm, dist)
    np.testing.assert_array_equal(dec.offset_q3, off)
    broken = bytearray(cap)
    broken[40] ^= 0x01
    with pytest.raises(LidarChecksumError):
        rp.decode_capsule(bytes(broken))


def test_capsule_interpolation_as_sdk():
    d = np.full(32, 1000)
    prev = rp.decode_capsule(rp.encode_capsule(10.0, False, d))
    cur = rp.decode_capsule(rp.encode_capsule(20.0, False, d))
    ang, dist, start = rp.capsule_to_nodes(prev, cur)
    np.testing.assert_allclose(ang / 64.0, 10.0 + np.arange(32) * 10.0 / 32, atol=1 / 64)
    assert not start.any()
    # An offset of 8 q3 = 1 degree is subtracted from the interpolated angle.
    off = np.zeros(32, int)
    off[3] = 8
    prev_o = rp.decode_capsule(rp.encode_capsule(10.0, False, d, off))
    ang_o, _, _ = rp.capsule_to_nodes(prev_o, cur)
    assert ang_o[3] / 64.0 == pytest.approx(10.0 + 3 * 10.0 / 32 - 1.0, abs=1 / 64)
    # Across 0 degrees: 355 -> 5 spans 10 degrees; the first sample at or past 360 starts a scan.
    prev_w = rp.decode_capsule(rp.encode_capsule(355.0, False, d))
    cur_w = rp.decode_capsule(rp.encode_capsule(5.0, False, d))
    ang_w, _, start_w = rp.capsule_to_nodes(prev_w, cur_w)
    expect = (355.0 + np.arange(32) * 10.0 / 32) % 360.0
    np.testing.assert_allclose(ang_w / 64.0, expect, atol=1 / 64)
    assert np.flatnonzero(start_w).tolist() == [16]  # 355 + 16 * 10/32 = 360


def test_dense_capsule_round_trip_and_checksum():
    dist = np.arange(40) * 1500 + 3  # up to 58503 mm: more than an express capsule's 14 bits hold
    cap = rp.encode_dense_capsule(200.25, True, dist)
    assert len(cap) == 84 and cap[0] >> 4 == 0xA and cap[1] >> 4 == 0x5
    assert cap[2:4] == (round(200.25 * 64) | 0x8000).to_bytes(2, "little")  # start angle q6 + new-scan bit
    assert cap[4:6] == (3).to_bytes(2, "little") and cap[82:84] == (39 * 1500 + 3).to_bytes(2, "little")
    dec = rp.decode_dense_capsule(cap)
    assert dec.start_angle_q6 == round(200.25 * 64) and dec.new_scan
    np.testing.assert_array_equal(dec.distance_mm, dist)
    assert not dec.offset_q3.any()
    broken = bytearray(cap)
    broken[50] ^= 0x04
    with pytest.raises(LidarChecksumError):
        rp.decode_dense_capsule(bytes(broken))
    with pytest.raises(ValueError):
        rp.encode_dense_capsule(0.0, False, np.full(40, 70000))


def test_dense_interpolation_as_sdk():
    """40 samples from one start angle to the next, the q16 step truncated as the SDK's integer
    division: 10 degrees = 2560 q8, (2560 << 8) // 40 = 16384 q16 = 0.25 degree exactly; 7 degrees
    = 1792 q8, (1792 << 8) // 40 = 11468 (11468.8 truncated)."""
    d = np.full(40, 1000)
    prev = rp.decode_dense_capsule(rp.encode_dense_capsule(10.0, False, d))
    cur = rp.decode_dense_capsule(rp.encode_dense_capsule(20.0, False, d))
    ang, dist, start = rp.capsule_to_nodes(prev, cur)
    np.testing.assert_array_equal(ang, (10 * 64) + np.arange(40) * 16)  # q6: 0.25 degree = 16
    assert not start.any() and (dist == 1000).all()
    raw, inc = rp.capsule_angles_q16(prev, rp.decode_dense_capsule(rp.encode_dense_capsule(17.0, False, d)))
    assert inc == 11468 and raw[39] == (10 * 64 << 10) + 39 * 11468
    prev_w = rp.decode_dense_capsule(rp.encode_dense_capsule(355.0, False, d))
    cur_w = rp.decode_dense_capsule(rp.encode_dense_capsule(5.0, False, d))
    ang_w, _, start_w = rp.capsule_to_nodes(prev_w, cur_w)
    np.testing.assert_allclose(ang_w / 64.0, (355.0 + np.arange(40) * 0.25) % 360.0)
    assert np.flatnonzero(start_w).tolist() == [20]  # 355 + 20 * 0.25 = 360


def test_dense_parser_revolutions_resync_and_checksum_errors():
    n = 400
    ang = np.arange(n) * 360.0 / n
    dist = np.linspace(150, 40000, n).round()
    caps = [rp.encode_dense_capsule(ang[k], rev == 0 and k == 0, dist[k:k + 40])
            for rev in range(4) for k in range(0, n, 40)]
    bad = bytearray(caps[14])
    bad[20] ^= 0x10
    caps[14] = bytes(bad)
    stream = b"\x13\x37" + b"".join(caps[:25]) + rp.DENSE_DESCRIPTOR.encode() + b"".join(caps[25:])
    p = rp.ScanParser("dense")
    revs = p.feed(stream, 0)
    assert p.counters["checksum_errors"] == 1 and p.counters["descriptors_skipped"] == 1
    assert p.counters["bytes_discarded"] >= 2
    good = [r for r in revs if len(r.angle_deg) == n]
    assert len(good) >= 1
    np.testing.assert_allclose(good[-1].angle_deg, ang, atol=1 / 64)
    np.testing.assert_array_equal(good[-1].distance_mm, dist)  # whole mm, beyond the express range
    assert (good[-1].quality == rp.EXPRESS_QUALITY).all()
    with pytest.raises(ValueError):
        rp.ScanParser("bogus")


def _revolutions(n_rev, n=360):
    ang = np.arange(n) * 360.0 / n
    dist = 500.0 + 10.0 * np.arange(n)
    one = b"".join(rp.encode_node(k == 0, 47, ang[k], dist[k]) for k in range(n))
    return ang, dist, one * n_rev


def test_standard_parser_chunks_and_revolutions():
    ang, dist, data = _revolutions(3)
    whole = rp.ScanParser("standard").feed(data, 1)
    assert len(whole) == 2  # the third revolution completes only when a fourth starts
    np.testing.assert_allclose(whole[0].angle_deg, ang, atol=1 / 64)
    np.testing.assert_allclose(whole[0].distance_mm, dist, atol=0.25)
    p = rp.ScanParser("standard")
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.choice(len(data), 40, replace=False))
    got = []
    for k, chunk in enumerate(np.split(np.frombuffer(data, np.uint8), cuts)):
        got += p.feed(chunk.tobytes(), 100 + k)
    assert len(got) == 2
    np.testing.assert_array_equal(got[1].distance_mm, whole[1].distance_mm)
    assert got[0].t_start_ns <= got[0].t_end_ns <= got[1].t_start_ns


def test_standard_parser_resyncs_after_garbage_and_skips_descriptor():
    ang, dist, data = _revolutions(4)
    k = 5 * 400 + 2  # inside a node of the second revolution
    dirty = data[:k] + b"\x00\x00\x00" + data[k:]
    i_desc = 5 * 720
    dirty = dirty[:i_desc + 3] + rp.SCAN_DESCRIPTOR.encode() + dirty[i_desc + 3:]
    p = rp.ScanParser("standard")
    revs = p.feed(dirty, 0)
    assert len(revs) == 3
    assert p.counters["bytes_discarded"] > 0 and p.counters["resyncs"] >= 1
    assert p.counters["descriptors_skipped"] == 1
    # The revolution hit by the garbage loses the damaged node and may gain a bogus one
    # (standard nodes have no checksum), nothing more.
    assert 358 <= len(revs[0].angle_deg) <= 361
    np.testing.assert_allclose(revs[2].distance_mm, dist, atol=0.25)


def test_express_parser_counts_checksum_errors_and_recovers():
    n = 320
    ang = np.arange(n) * 360.0 / n
    dist = np.linspace(200, 9000, n).round()
    caps = []
    for rev in range(4):
        for k in range(0, n, 32):
            caps.append(rp.encode_capsule(ang[k], rev == 0 and k == 0, dist[k:k + 32]))
    bad = bytearray(caps[15])
    bad[30] ^= 0x10
    caps[15] = bytes(bad)
    p = rp.ScanParser("express")
    revs = p.feed(b"\x13\x37" + b"".join(caps), 0)
    assert p.counters["checksum_errors"] == 1
    good = [r for r in revs if len(r.angle_deg) == n]
    assert len(good) >= 2
    np.testing.assert_allclose(good[-1].angle_deg, ang, atol=1 / 64)
    np.testing.assert_array_equal(good[-1].distance_mm, dist)


def test_device_units_to_scan_conventions():
    scan = raw_scan_from_device(np.array([0.0, 90.0, 180.0, 270.0]), np.array([1000.0, 0.0, 2500.0, 4.0]),
                                np.zeros(4), 5, 9)
    np.testing.assert_allclose(scan.angles, [0.0, -np.pi / 2, np.pi, np.pi / 2], atol=1e-6)
    assert scan.ranges[1] == np.inf
    np.testing.assert_allclose(scan.ranges[[0, 2, 3]], [1.0, 2.5, 0.004])
    assert scan.ranges.dtype == np.float32 and scan.angles.dtype == np.float32


def test_bin_uniform_keeps_nearest_and_marks_empty_beams():
    scan = RawScan(
        angles=np.array([0.0, 0.001, np.pi / 2, np.pi / 2 + 0.002], np.float32),
        ranges=np.array([3.0, 2.0, np.inf, np.nan], np.float32),
        intensities=np.zeros(4, np.float32),
        t_start_ns=0,
        t_end_ns=1,
    )
    amin, inc, ranges, _ = bin_uniform(scan, 4)
    assert inc == pytest.approx(np.pi / 2) and amin == pytest.approx(-np.pi / 2)
    # beams at -pi/2, 0, pi/2, pi
    assert ranges[1] == 2.0 and ranges[2] == np.inf
    assert np.isnan(ranges[0]) and np.isnan(ranges[3])


def test_the_lidar_service_passes_the_device_options_on():
    from antnav.services.lidar.service import LidarServiceParams, make_serial_backend
    from antnav.services.runtime.params import build_params

    rp_backend = make_serial_backend(build_params(LidarServiceParams, {
        "backend": "rplidar", "port": "/dev/null", "scan_mode": "express", "express_mode": 3}, "lidar"))
    assert rp_backend.rp_params.scan_mode == "express" and rp_backend.rp_params.express_mode == 3
    yd_backend = make_serial_backend(build_params(LidarServiceParams, {
        "backend": "ydlidar", "port": "/dev/null", "intensity": True}, "lidar"))
    assert yd_backend.yd_params.intensity is True
    with pytest.raises(ValueError):
        from antnav.services.lidar.rplidar_backend import RplidarParams, SerialParams

        RplidarParams(SerialParams("/dev/null"), express_mode=256)


def test_ultra_varbitscale_as_the_sdk():
    # Values from public tests of ports of the SDK's _varbitscale_decode.
    for scaled, value, level in [(0x1E0, 0x1E0, 0), (0x20B, 0x216, 1), (0x219, 0x232, 1), (0x504, 0x810, 2),
                                 (0x507, 0x81C, 2), (0x51E, 0x878, 2), (1000, 1488, 1), (2000, 5760, 3),
                                 (1500, 2928, 2), (0, 0, 0)]:
        assert rp.varbitscale_decode(scaled) == (value, level), scaled
    assert rp.varbitscale_decode(0xFFF)[0] == rp.MAX_DISTANCE_MM_ULTRA == 28656
    for mm in range(0, rp.MAX_DISTANCE_MM_ULTRA + 1, 3):  # the encoder rounds down onto the scale
        scaled = rp.varbitscale_encode(mm)
        assert rp.varbitscale_decode(scaled)[0] <= mm < rp.varbitscale_decode(scaled + 1)[0] or scaled == 0xFFF


def test_ultra_cabin_hand_computed():
    """Cabin 0: major 0x20B (534 mm, level 1), prediction 1 = -3 -> -3 << 1 + 534 = 528 mm,
    prediction 2 = 511 (no return). Cabin 1: major 0 (no return) and the next major 0x1E0 (480,
    level 0): its prediction 1 = +5 borrows the next base -> 485 mm; prediction 2 = -7 -> 473."""
    words = np.zeros(32, np.int64)
    words[0] = 0x20B | ((-3 & 0x3FF) << 12) | (511 << 22)
    words[1] = 0 | (5 << 12) | ((-7 & 0x3FF) << 22)
    words[2] = 0x1E0
    prev = rp.UltraCapsule(0, False, words)
    cur = rp.UltraCapsule(30 * 64, False, np.zeros(32, np.int64))
    dist = rp.ultra_distances_mm(prev, cur)
    assert dist[:7].tolist() == [534, 528, 0, 0, 485, 473, 480]
    body = struct.pack("<H", 0) + words.astype("<u4").tobytes()
    cap = rp._with_checksum(body)
    assert len(cap) == 132 and rp.decode_ultra_capsule(cap).cabins.tolist() == words.tolist()
    broken = bytearray(cap)
    broken[100] ^= 0x20
    with pytest.raises(LidarChecksumError):
        rp.decode_ultra_capsule(bytes(broken))


def test_ultra_angles_as_the_sdk():
    """The step (diff_q8 << 3) // 3 over 96 samples, less the SDK's optical offset: at 1000 mm,
    k2 = 98361 // 4000 = 24, offset int(8 pi 2^16 / 180) - (24 << 6) - 24^3 // 98304 = 9150 - 1536
    = 7614 (radians q16) = int(7614 * 180 / 3.14159265) = 436250 q16 degrees (6.657 degrees);
    below 50 mm it is 7.5 degrees (491483)."""
    assert rp.ultra_angle_offset_q16(np.array([1000, 10, 0])).tolist() == [436250, 491483, 491483]
    d = np.full(96 * 2, 1000.0)
    caps = [rp.decode_ultra_capsule(c) for c in rp.encode_ultra_capsules([10.0, 40.0], False, d, 1000.0)]
    angle_q6, dist, start = rp.ultra_to_nodes(caps[0], caps[1])
    assert (dist == 1000).all() and not start.any()
    inc = ((40 * 64 << 2) - (10 * 64 << 2) << 3) // 3
    raw = ((10 * 64) << 10) + inc * np.arange(96)
    np.testing.assert_array_equal(angle_q6, (raw - 436250) >> 10)


def test_ultra_round_trip_and_parser():
    n = 96 * 4
    ang = np.arange(n) * 360.0 / n
    dist = (2000 + 1500 * np.sin(np.arange(n) / 40.0)).round()  # smooth: every prediction in range
    dist[100] = 0
    per = rp.SAMPLES_PER_ULTRA_CAPSULE
    revs = []
    for rev in range(3):
        revs += rp.encode_ultra_capsules(ang[::per], rev == 0, dist, next_first_mm=dist[0])
    bad = bytearray(revs[6])
    bad[40] ^= 0x01
    revs[6] = bytes(bad)
    p = rp.ScanParser("ultra")
    out = p.feed(b"\x00" + b"".join(revs) + rp.ULTRA_DESCRIPTOR.encode(), 0)
    assert p.counters["checksum_errors"] == 1 and p.counters["descriptors_skipped"] == 1
    full = [r for r in out if len(r.distance_mm) == n]
    assert full
    got = np.sort(full[-1].distance_mm)
    step = np.array([2 ** rp.varbitscale_decode(rp.varbitscale_encode(int(v)))[1] for v in np.sort(dist)])
    assert np.all(np.abs(got - np.sort(dist)) <= 2 * step)  # the scale's step, twice at most (prediction)
    assert (full[-1].distance_mm == 0).sum() == 1  # the one no-return sample, nothing lost
