"""The RPLIDAR backend against the RPLIDAR emulator on a pseudo-terminal (no zenoh)."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from antnav.services.sim.emulators.emulated_lidar import synthetic_room, to_device_units
from antnav.services.sim.emulators.rplidar_emulator import RplidarEmulator, RplidarEmulatorParams, resample_nearest
from antnav.services.common.protocols import rplidar as rp
from antnav.services.lidar.backends import LidarDeviceError, LidarDisconnected
from antnav.services.lidar.rplidar_backend import RplidarBackend, RplidarParams, SerialParams

ANGLE_TOL = np.deg2rad(1 / 64) + 1e-6  # q6 degrees, plus float32 rounding
RATE = 25.0  # revolutions per second: fast, to keep the tests short


def _source():
    """The synthetic room with a few no-return beams."""
    angles, ranges = synthetic_room(n_beams=360)()
    ranges = ranges.copy()
    ranges[100:110] = np.inf
    return lambda: (angles, ranges)


def _backend(path, mode, **kw):
    serial = SerialParams(path, poll_s=0.01, reply_timeout_s=0.5, settle_s=0.005,
                          backoff_initial_s=0.05, backoff_max_s=0.2)
    return RplidarBackend(RplidarParams(serial, scan_mode=mode, **kw))


def _expected(source, mode, n_express):
    deg, mm = to_device_units(*source())
    if mode != "standard":
        deg, mm = resample_nearest(deg, mm, n_express)
        mm = np.rint(mm)
    ccw = np.mod(-np.deg2rad(deg) + np.pi, 2 * np.pi) - np.pi
    return ccw, np.where(mm > 0, mm / 1000.0, np.inf)


def _angle_diff(a, b):
    return np.abs(np.mod(a - b + np.pi, 2 * np.pi) - np.pi)


def _assert_matches(scan, source, mode, n_express=640):
    ang, rng = _expected(source, mode, n_express)
    assert len(scan) == len(ang)
    assert np.max(_angle_diff(scan.angles, ang)) <= ANGLE_TOL
    assert np.array_equal(np.isinf(scan.ranges), np.isinf(rng))
    fin = np.isfinite(rng)
    tol = 0.25e-3 if mode == "standard" else 0.5e-3  # q2 mm / whole mm, in metres
    assert np.max(np.abs(scan.ranges[fin] - rng[fin])) <= tol + 1e-6
    assert scan.t_start_ns <= scan.t_end_ns  # arrival times: equal when a stalled host reads it in one go


@pytest.fixture(params=["standard", "express", "dense"])
def rig(request):
    """mode "dense": an express scan answered with dense capsules (as some models do in some modes)."""
    source = _source()
    answer = "dense" if request.param == "dense" else "capsule"
    emu = RplidarEmulator(RplidarEmulatorParams(scan_rate_hz=RATE, express_answer=answer), source).start()
    backend = _backend(emu.path, "standard" if request.param == "standard" else "express")
    backend.open()
    assert backend.stream == request.param  # the parser follows the answer type the device announced
    yield request.param, emu, backend, source
    backend.close()
    emu.stop()


def test_scans_match_the_emulator(rig):
    mode, emu, backend, source = rig
    assert backend.info.model == emu.params.model
    assert (backend.info.firmware_major, backend.info.firmware_minor) == emu.params.firmware
    assert backend.device_health.status == rp.HEALTH_OK
    for _ in range(2):
        scan = backend.read_scan(1.0)
        assert scan is not None
        _assert_matches(scan, source, mode)
    assert backend.health["revolutions"] == 2


def test_survives_garbage_bad_checksum_and_partial_packet(rig):
    mode, emu, backend, source = rig
    assert backend.read_scan(1.0) is not None
    emu.inject_garbage(bytes([0x00, 0x13, 0xFE, 0x5A, 0x00]) * 4)
    emu.corrupt_next(1)
    emu.send_partial(1)

    # The emulator applies the faults between two packets of its own loop, so on a busy host a
    # revolution or two may come out before them: read until the backend has met all of the
    # damage, then a complete, correct revolution must follow.
    def damage_met() -> bool:
        h = backend.health
        return h["bytes_discarded"] > 0 and h["resyncs"] > 0 and (mode == "standard" or h["checksum_errors"] >= 1)

    for _ in range(50):
        if damage_met():
            break
        backend.read_scan(5.0)
    assert damage_met(), backend.health
    good = None
    for _ in range(6):  # the damaged revolution(s) may be short; complete ones follow
        scan = backend.read_scan(5.0)
        if scan is not None and len(scan) == (360 if mode == "standard" else 640):
            try:
                _assert_matches(scan, source, mode)
                good = scan
                break
            except AssertionError:
                continue
    assert good is not None


def test_unplug_gives_a_clear_error_then_recovers(rig):
    mode, emu, backend, source = rig
    assert backend.read_scan(1.0) is not None
    scans_before = emu.commands.count(rp.CMD_SCAN if mode == "standard" else rp.CMD_EXPRESS_SCAN)
    emu.unplug(down_s=0.3)
    errors, scan = [], None
    t_end = time.monotonic() + 5.0
    while scan is None and time.monotonic() < t_end:
        try:
            scan = backend.read_scan(0.5)
        except LidarDisconnected as exc:
            errors.append(exc)
    assert errors, "the unplug must surface as LidarDisconnected"
    assert "lost" in str(errors[0])
    assert scan is not None
    _assert_matches(scan, source, mode)
    assert backend.health["disconnects"] == 1 and backend.health["reconnects"] == 1
    # The backend re-issued the scan start on the new port.
    assert emu.commands.count(rp.CMD_SCAN if mode == "standard" else rp.CMD_EXPRESS_SCAN) == scans_before + 1


def test_health_error_refuses_to_start():
    emu = RplidarEmulator(RplidarEmulatorParams(health_status=rp.HEALTH_ERROR, health_error_code=0x8001)).start()
    try:
        backend = _backend(emu.path, "standard")
        with pytest.raises(LidarDeviceError, match="0x8001"):
            backend.open()
        assert rp.CMD_SCAN not in emu.commands
    finally:
        emu.stop()


def test_missing_port_is_a_disconnect_error(tmp_path):
    backend = _backend(str(tmp_path / "nothing"), "standard")
    with pytest.raises(LidarDisconnected):
        backend.open()


def test_emulator_runs_as_a_program(tmp_path):
    link = str(tmp_path / "rplidar")
    env = dict(os.environ, PYTHONPATH=os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "antnav.services.sim.emulators.rplidar_emulator", "--link", link, "--rate", str(RATE)],
        stdout=subprocess.PIPE, text=True, env=env,
    )
    try:
        line = proc.stdout.readline()
        assert link in line
        backend = _backend(link, "express")
        backend.open()
        scan = next((s for s in (backend.read_scan(5.0) for _ in range(5)) if s is not None), None)
        backend.close()
        assert scan is not None, "no revolution from the emulator program"
        _assert_matches(scan, synthetic_room(), "express")
    finally:
        proc.terminate()
        proc.wait(timeout=5)


def test_an_express_answer_it_cannot_read_is_a_clear_error():
    """A device answering an express scan with another answer type (here 0x83): refused, with the
    answer and the three expected named."""

    class OtherAnswer(RplidarEmulator):
        def _handle(self, cmd, payload):
            if cmd == rp.CMD_EXPRESS_SCAN:
                self.commands.append(cmd)
                self.express_payloads.append(payload)
                self.port.write(rp.Descriptor(rp.CAPSULE_LEN, rp.SEND_MODE_STREAM, 0x83).encode())
                return
            super()._handle(cmd, payload)

    emu = OtherAnswer(RplidarEmulatorParams(scan_rate_hz=RATE), _source())
    emu.express_payloads = []
    emu.start()
    backend = _backend(emu.path, "express", express_mode=2)
    try:
        with pytest.raises(rp.LidarProtocolError, match="40 83") as err:
            backend.open()
        assert all(code in str(err.value) for code in ("40 82", "40 85", "84 00 00 40 84"))
        assert [p[0] for p in emu.express_payloads] == [2]  # the working mode asked for
    finally:
        backend.close()
        emu.stop()


def _ultra_expected(source, n):
    """What the backend must give for an emulator sending ultra capsules: the emulator's capsules
    decoded with the codec (the format is lossy: its scale, its prediction range, its optical
    offset), as (angle ccw rad, range m) pairs sorted by angle."""
    from antnav.services.sim.emulators.rplidar_emulator import ULTRA_SWEEP_AHEAD_DEG

    deg, mm = resample_nearest(*to_device_units(*source()), n)
    per = rp.SAMPLES_PER_ULTRA_CAPSULE
    caps = [rp.decode_ultra_capsule(c) for c in
            rp.encode_ultra_capsules(deg[::per] + ULTRA_SWEEP_AHEAD_DEG, False, mm, next_first_mm=mm[0])]
    angle_q6, dist = [], []
    for k, cap in enumerate(caps):
        a, d, _start = rp.ultra_to_nodes(cap, caps[(k + 1) % len(caps)])
        angle_q6.append(a)
        dist.append(d)
    ang = np.mod(-np.deg2rad(np.concatenate(angle_q6) / 64.0) + np.pi, 2 * np.pi) - np.pi
    rng = np.where(np.concatenate(dist) > 0, np.concatenate(dist) / 1000.0, np.inf)
    order = np.argsort(ang, kind="stable")
    return ang[order], rng[order]


def test_ultra_capsules_from_the_emulator():
    source, n = _source(), 576  # 6 ultra capsules of 96 samples per revolution
    params = RplidarEmulatorParams(scan_rate_hz=RATE, express_answer="ultra", express_samples=n)
    emu = RplidarEmulator(params, source).start()
    backend = _backend(emu.path, "express")
    try:
        backend.open()
        assert backend.stream == "ultra"
        exp_ang, exp_rng = _ultra_expected(source, n)
        for _ in range(2):
            scan = backend.read_scan(1.0)
            assert scan is not None and len(scan) == n
            order = np.argsort(scan.angles, kind="stable")
            assert np.max(_angle_diff(scan.angles[order], exp_ang)) <= ANGLE_TOL
            np.testing.assert_array_equal(scan.ranges[order], exp_rng.astype(np.float32))
        # The format's loss: predictions out of range become no return; most returns survive.
        _deg, mm = resample_nearest(*to_device_units(*source()), n)
        assert np.isfinite(exp_rng).sum() >= 0.9 * (mm > 0).sum()
        emu.corrupt_next(1)
        for _ in range(3):
            backend.read_scan(1.0)
        assert backend.health["checksum_errors"] >= 1
    finally:
        backend.close()
        emu.stop()
