"""The YDLIDAR backend against the YDLIDAR emulator on a pseudo-terminal (no zenoh)."""
import time

import numpy as np
import pytest

from antnav.services.sim.emulators.emulated_lidar import synthetic_room, to_device_units
from antnav.services.sim.emulators.ydlidar_emulator import YdlidarEmulator, YdlidarEmulatorParams, emulated_intensity
from antnav.services.common.protocols import ydlidar as yd
from antnav.services.lidar.backends import LidarDeviceError, LidarDisconnected
from antnav.services.lidar.serial_link import SerialParams
from antnav.services.lidar.ydlidar_backend import YdlidarBackend, YdlidarParams

SOURCE = synthetic_room(n_beams=400)


def _backend(path, correct=False, intensity=False):
    serial = SerialParams(path, baudrate=128000, poll_s=0.01, reply_timeout_s=0.5, settle_s=0.005,
                          backoff_initial_s=0.05, backoff_max_s=0.2)
    return YdlidarBackend(YdlidarParams(serial, correct_angles=correct, intensity=intensity))


def _expected():
    deg, mm = to_device_units(*SOURCE())
    return deg, mm


def _check(scan, correct=False):
    deg, mm = _expected()
    assert len(scan) == len(deg)
    exp_deg = deg + (yd.angle_correction_deg(np.rint(mm * 4) / 4) if correct else 0.0)
    exp = np.mod(-np.deg2rad(exp_deg) + np.pi, 2 * np.pi) - np.pi
    diff = np.abs(np.mod(scan.angles - exp + np.pi, 2 * np.pi) - np.pi)
    # Packet end angles are q6; the samples between them are interpolated.
    assert diff.max() <= np.deg2rad(2 / 64) + 1e-6
    np.testing.assert_allclose(scan.ranges, mm / 1000.0, atol=0.25e-3 + 1e-6)


@pytest.fixture
def rig():
    emu = YdlidarEmulator(YdlidarEmulatorParams(scan_rate_hz=25.0), SOURCE).start()
    backend = _backend(emu.path)
    backend.open()
    yield emu, backend
    backend.close()
    emu.stop()


def test_scan_matches_and_survives_faults(rig):
    emu, backend = rig
    assert backend.device_health == (0, 0)
    _check(backend.read_scan(1.0))
    emu.inject_garbage(b"\xaa\x00\x13\x37")
    emu.corrupt_next(1)
    emu.send_partial(1)
    complete = None
    for _ in range(6):
        scan = backend.read_scan(1.0)
        if scan is not None and len(scan) == 400:
            complete = scan
            break
    assert complete is not None
    _check(complete)
    assert backend.health["checksum_errors"] >= 1 and backend.health["bytes_discarded"] > 0


def test_unplug_and_recover(rig):
    emu, backend = rig
    assert backend.read_scan(1.0) is not None
    emu.unplug(0.2)
    errors, scan = 0, None
    deadline = time.monotonic() + 5.0
    while scan is None and time.monotonic() < deadline:
        try:
            scan = backend.read_scan(0.5)
        except LidarDisconnected:
            errors += 1
    assert errors >= 1 and scan is not None
    assert backend.health["reconnects"] == 1
    assert emu.commands.count(yd.CMD_SCAN) == 2


def test_angle_correction_applied_by_the_backend():
    emu = YdlidarEmulator(YdlidarEmulatorParams(scan_rate_hz=25.0), SOURCE).start()
    try:
        backend = _backend(emu.path, correct=True)
        backend.open()
        _check(backend.read_scan(1.0), correct=True)
        backend.close()
    finally:
        emu.stop()


def test_health_error_refuses_to_start():
    emu = YdlidarEmulator(YdlidarEmulatorParams(health_status=2, health_error_code=0x0102)).start()
    try:
        with pytest.raises(LidarDeviceError, match="0x0102"):
            _backend(emu.path).open()
    finally:
        emu.stop()


def test_a_model_with_intensity():
    """3-byte samples: whole-mm ranges and the device's intensities, through faults as well."""
    emu = YdlidarEmulator(YdlidarEmulatorParams(scan_rate_hz=25.0, intensity=True), SOURCE).start()
    try:
        backend = _backend(emu.path, intensity=True)
        backend.open()
        _deg, mm = _expected()
        scan = backend.read_scan(1.0)
        assert len(scan) == len(mm)
        np.testing.assert_allclose(scan.ranges, np.rint(mm) / 1000.0, atol=1e-6)
        np.testing.assert_array_equal(scan.intensities, emulated_intensity(np.rint(mm)))
        assert scan.intensities.max() > 0
        emu.corrupt_next(1)
        complete = None
        for _ in range(6):
            scan = backend.read_scan(1.0)
            if scan is not None and len(scan) == len(mm):
                complete = scan
                break
        assert complete is not None and backend.health["checksum_errors"] >= 1
        np.testing.assert_array_equal(complete.intensities, emulated_intensity(np.rint(mm)))
        backend.close()
    finally:
        emu.stop()
