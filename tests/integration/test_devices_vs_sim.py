"""The serial backends against their emulators give what the `sim` backends give, within the protocols.

LiDAR: the RPLIDAR emulator's range source is the simulated world's sweep; one revolution read
with `RplidarBackend` and turned into a `Scan` by the lidar service's `scan_from_raw` must equal
the sim backend's `Scan` (`SimCore.scan_msg`) beam for beam, on the same beam lattice.
Tolerances, from the protocol:
  distance  standard nodes carry q2 mm, rounded: |error| <= 1/8 mm; express samples carry whole
            mm, rounded: |error| <= 1/2 mm (plus float32 rounding of metres, < 1 um at 3 m).
  angle     q6 (1/64 degree). The world's beams lie on multiples of 0.5 degree, which q6 holds
            exactly, so in standard mode every node lands on its own beam and all 720 agree.
            Express samples are evenly spread between capsule start angles (768 per revolution
            here, 0.46875 degree apart), so some fall within 1/64 degree of the edge between two
            beams; such a sample may be binned into the beam beside the one it was taken for.
            A beam that disagrees must be explained that way: one of its samples lies within
            1/64 degree of its edge with a neighbour, and the beam holds that neighbour's range.
Motor: the same `cmd_vel` sequence through `MotorStage`; path A sets the world's wheels as the
sim backend does, path B goes through `RosArduinoBackend` -> pty -> emulator -> `wheel_sink`.
Path B must equal path A run with the wheel speeds rounded to whole ticks per PID frame, and
differ from path A by no more than the bound that rounding implies (derived at the test).
Stack: `antnav sim --emulate-devices` reaches the default scenario's goal with the serial
backends on the emulated devices, and refuses lockstep.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from antnav.messages import CmdVel, Scan
from antnav.services.sim.emulators.motor_emulator import MotorEmulator, MotorEmulatorParams
from antnav.services.sim.emulators.rplidar_emulator import RplidarEmulator, RplidarEmulatorParams
from antnav.services.lidar.rplidar_backend import RplidarBackend, RplidarParams, SerialParams
from antnav.services.lidar.service import LidarServiceParams, scan_from_raw
from antnav.services.motor.rosarduino_backend import RosArduinoBackend, RosArduinoParams, rad_s_to_ticks_per_frame
from antnav.services.motor.service import MotorParams, MotorStage
from antnav.services.sim import scenarios as scenarios_pkg
from antnav.services.sim.scenario import Pose, load_scenario
from antnav.services.runtime import MemoryBus, ServiceConfig
from antnav.services.sim.emulators.hosted import device_paths
from antnav.services.sim.service import SimCore, SimParams, SimService
from antnav.stack.profile import stack_params
from antnav.services.runtime.mcapfile import iter_messages

S = 1_000_000_000
SCENARIO = load_scenario("default")
# Poses clear of the default scenario's boxes, seeing some of them within the 3 m range.
POSES = [(0.0, 0.0, 0.0), (1.3, 0.4, 0.7), (3.1, -0.1, -2.0), (4.9, 0.6, 2.6)]
EXPRESS_SAMPLES = 768  # a multiple of 32 above 720, so every 0.5-degree beam gets a sample
Q6_RAD = math.radians(1.0 / 64.0)
F32 = 1e-6  # float32 metres at a few metres
DIST_TOL = {"standard": 0.125e-3 + F32, "express": 0.5e-3 + F32}


def _sim_at(pose) -> SimCore:
    x, y, yaw = pose
    return SimCore(dataclasses.replace(SCENARIO, start=Pose(x, y, yaw)), SimParams())


def _lidar_params() -> LidarServiceParams:
    lidar = SCENARIO.lidar
    return LidarServiceParams(backend="rplidar", port="emulated", beams=lidar.beams, range_min=lidar.range_min,
                              range_max=lidar.range_max)


def _read_revolution(source, mode):
    """One full revolution from an emulator fed by ``source`` (a fresh device, so it is not stale)."""
    params = RplidarEmulatorParams(scan_rate_hz=20.0, express_samples=EXPRESS_SAMPLES)
    with RplidarEmulator(params, source) as emu:
        backend = RplidarBackend(RplidarParams(SerialParams(emu.path, poll_s=0.01, settle_s=0.005),
                                               scan_mode=mode, motor="none"))
        backend.open()
        try:
            raw = backend.read_scan(2.0)
        finally:
            backend.close()
    assert raw is not None, "no revolution from the emulator"
    return raw


def _same(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """Beam-wise agreement: both no return, both invalid, or both finite within ``tol``."""
    both_inf = np.isinf(a) & np.isinf(b)
    both_nan = np.isnan(a) & np.isnan(b)
    with np.errstate(invalid="ignore"):
        close = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= tol)
    return both_inf | both_nan | close


def _edge_explained(raw, dev, sim, tol) -> np.ndarray:
    """Beams that hold a neighbour's range because one of their samples lies within 1/64 degree of
    the edge with that neighbour (the angle quantisation's allowance)."""
    n, inc = len(sim.ranges), sim.angle_increment
    pos = (raw.angles.astype(np.float64) - sim.angle_min) / inc
    nearest = np.rint(pos)
    beam = nearest.astype(np.int64) % n
    frac = pos - nearest  # offset from the beam's centre, in beams, in [-0.5, 0.5]
    near_edge = (0.5 - np.abs(frac)) * inc <= Q6_RAD + 1e-7
    neighbour = (beam + np.where(frac >= 0, 1, -1)) % n
    explained = np.zeros(n, bool)
    for b, nb in zip(beam[near_edge], neighbour[near_edge]):
        explained[b] |= bool(_same(dev.ranges[b : b + 1], sim.ranges[nb : nb + 1], tol)[0])
    return explained


@pytest.mark.parametrize("mode", ["standard", "express"])
def test_rplidar_backend_on_the_emulator_gives_the_sim_scan(mode):
    agree_total, beams_total, worst_agreeing, worst_explained, edge_no_return = 0, 0, 0.0, 0.0, 0
    for pose in POSES:
        core = _sim_at(pose)
        world = core.world
        assert world.clearance(world.pose[0], world.pose[1]) > 0.0
        sim = core.scan_msg(stamp=1)  # what the sim backend publishes
        angles, ranges = world.beam_angles, world.scan()
        np.testing.assert_array_equal(ranges, sim.ranges)  # noise-free scenario: the sweep is repeatable
        assert np.isfinite(ranges).sum() > 40, "the pose should see obstacles"

        raw = _read_revolution(lambda: (angles, ranges), mode)
        dev = scan_from_raw(raw, _lidar_params(), seq=0, stamp=1)

        # The same beam lattice whichever backend publishes.
        assert (dev.angle_min, dev.angle_increment, len(dev.ranges)) == (
            sim.angle_min, sim.angle_increment, len(sim.ranges))
        assert not np.isnan(dev.ranges).any(), "every beam received a sample"
        tol = DIST_TOL[mode]
        agree = _same(dev.ranges, sim.ranges, tol)
        if mode == "standard":
            assert len(raw) == len(ranges)
            assert agree.all(), np.flatnonzero(~agree)
        else:
            assert len(raw) == EXPRESS_SAMPLES
            explained = _edge_explained(raw, dev, sim, tol)
            assert (agree | explained).all(), np.flatnonzero(~(agree | explained))
            assert agree.mean() >= 0.99
            off = ~agree
            both = off & np.isfinite(dev.ranges) & np.isfinite(sim.ranges)
            if both.any():
                worst_explained = max(worst_explained, float(np.max(np.abs(dev.ranges[both] - sim.ranges[both]))))
            edge_no_return += int((off & ~both).sum())
        fin = agree & np.isfinite(sim.ranges)
        worst_agreeing = max(worst_agreeing, float(np.max(np.abs(dev.ranges[fin] - sim.ranges[fin]))))
        agree_total += int(agree.sum())
        beams_total += len(agree)
    assert worst_agreeing <= DIST_TOL[mode]
    print(f"\n{mode}: {agree_total}/{beams_total} beams agree ({100 * agree_total / beams_total:.2f} %), "
          f"max range error {worst_agreeing * 1e3:.3f} mm; {beams_total - agree_total} beams hold a neighbour's "
          f"sample (angle quantisation), {edge_no_return} of them a no-return, the others off by up to "
          f"{worst_explained:.3f} m")


def _cmd_sequence(period_s: float, n: int):
    """Speeds inside the limits by more than one tick per frame, varied so that rounding matters."""
    for k in range(n):
        t = k * period_s
        v = 0.05 + 0.25 * min(1.0, t / 1.5)
        omega = 1.1 * math.sin(0.9 * t) + 0.037
        yield CmdVel(stamp=int(t * S) + 1, source_stamp=0, scan_stamp=0, v=v, omega=omega)


class FakeClock:
    """The emulator's time, moved by the test so its PID frames follow the simulated time."""

    def __init__(self):
        self.t = 0

    def __call__(self):
        return self.t


def test_serial_motor_backend_drives_the_world_as_the_sim_backend():
    robot = SCENARIO.robot
    pid_rate = 30.0
    stage = MotorStage(MotorParams(wheel_radius=robot.wheel_radius, wheel_base=robot.wheel_base,
                                   max_forward=robot.v_max, max_omega=robot.omega_max))
    # Rounding to whole ticks per frame: quantum q rad/s per wheel, error at most delta = q / 2.
    q = 2.0 * math.pi * pid_rate / robot.ticks_per_rev
    delta = q / 2.0
    r, b = robot.wheel_radius, robot.wheel_base
    assert robot.slip == 0.0 and robot.encoder_noise == 0.0  # the bound below assumes exact wheels

    def quantised(w: float) -> float:
        # what the emulated firmware's wheel_sink reports for the backend's integer target
        return rad_s_to_ticks_per_frame(w, robot.ticks_per_rev, pid_rate) * q

    period, n = 1.0 / SCENARIO.lidar.rate_hz, 50  # one command per scan, 5 s
    a, qa, bb = _sim_at(POSES[0]), _sim_at(POSES[0]), _sim_at(POSES[0])
    clock = FakeClock()
    emu = MotorEmulator(MotorEmulatorParams(ticks_per_rev=float(robot.ticks_per_rev), pid_rate_hz=pid_rate),
                        wheel_sink=lambda left, right: setattr(bb, "wheels", (left, right)),
                        encoder_source=bb.world.ticks, clock=clock).start()
    backend = RosArduinoBackend(RosArduinoParams(emu.path, ticks_per_rev=float(robot.ticks_per_rev),
                                                 pid_rate_hz=pid_rate, boot_wait_s=0.0, reply_timeout_s=1.0))
    backend.open()
    poses = {"A": [], "Aq": [], "B": []}
    times = []
    try:
        for cmd in _cmd_sequence(period, n):
            wheels = stage.command(cmd, cmd.stamp)
            assert wheels is not None
            # Inside the body limits by more than the rounding, so the world's clamps never act.
            assert abs(cmd.v) + r * delta < robot.v_max and abs(cmd.omega) + 2 * r * delta / b < robot.omega_max
            a.wheels = wheels  # path A: the sim backend's WheelCmd set-points
            qa.wheels = (quantised(wheels[0]), quantised(wheels[1]))
            backend.set_wheel_speeds(*wheels)  # path B: the reply comes after wheel_sink ran
            for core in (a, qa, bb):
                core.advance(period)
            clock.t += int(period * S)
            assert backend.read_encoders() == bb.world.ticks()  # the firmware reports the world's wheels
            times.append(a.world.time_s)
            for key, core in (("A", a), ("Aq", qa), ("B", bb)):
                poses[key].append(core.world.pose)
    finally:
        backend.close()
        emu.stop()
    assert a.world.collisions == bb.world.collisions == 0
    A, Aq, B, t = np.array(poses["A"]), np.array(poses["Aq"]), np.array(poses["B"]), np.array(times)
    # Exactly the sim backend's motion once the speeds are whole ticks per frame.
    np.testing.assert_array_equal(B, Aq)
    # Bound on the rounding's effect. Each wheel's commanded speed differs by at most delta; the
    # world's acceleration limit w' = w + clip(target - w, +-a dt / r) is 1-Lipschitz in
    # max(|dw|, |dtarget|), so the actual wheel speeds differ by at most delta at every step.
    # Hence |dv| <= r delta and |domega| <= 2 r delta / b, and along the path
    #   |dyaw(t)| <= 2 r delta t / b,   |dp(t)| <= r delta t + v_max r delta t^2 / b.
    v_max = max(c.v for c in _cmd_sequence(period, n))
    yaw_bound = 2 * r * delta * t / b
    pos_bound = r * delta * t + v_max * r * delta * t**2 / b
    dyaw = np.abs(np.mod(B[:, 2] - A[:, 2] + np.pi, 2 * np.pi) - np.pi)
    dpos = np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1])
    assert np.all(dyaw <= yaw_bound + 1e-12)
    assert np.all(dpos <= pos_bound + 1e-12)
    assert dpos[-1] > 0.0  # the quantisation is real, so the bound is not vacuous
    travelled = a.world.distance_travelled
    assert travelled > 1.0
    print(f"\nmotor: quantum {q:.4f} rad/s per wheel; after {t[-1]:.1f} s and {travelled:.2f} m the serial path "
          f"differs from the sim path by {dpos.max() * 1e3:.1f} mm / {math.degrees(dyaw.max()):.2f} deg "
          f"(bound {pos_bound[-1] * 1e3:.0f} mm / {math.degrees(yaw_bound[-1]):.2f} deg)")


def _antnav_sim(folder, *args, timeout):
    cmd = [sys.executable, "-m", "antnav.cli", "sim", "--json", "--quiet", "--no-plot", *args]
    return subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=timeout)


def test_antnav_sim_with_emulated_devices_reaches_the_goal(tmp_path):
    """The whole stack in real time, the lidar and motor services on their serial backends."""
    record = tmp_path / "devices.mcap"
    # generous limits: a busy host slows a real-time run down (the robot waits on stale scans), so
    # the default scenario is given 180 s of simulated time instead of its 60
    scenario = tmp_path / "default-180s.yaml"
    text = (Path(scenarios_pkg.__file__).parent / "default.yaml").read_text()
    scenario.write_text(yaml.safe_dump({**yaml.safe_load(text), "time_limit_s": 180}))
    out = _antnav_sim(tmp_path, "--emulate-devices", "--scenario", str(scenario), "--record", str(record),
                      "--wall-limit", "300", timeout=420)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON summary; stderr={out.stderr[-3000:]!r}"
    s = json.loads(lines[-1])
    assert s["emulate_devices"] is True and s["lockstep"] is False
    assert s["reached"] is True and s["collisions"] == 0, s
    assert out.returncode == 0
    assert s["cycles"] > 50
    counts: dict[str, int] = {}
    lattice = set()
    for channel, message in iter_messages(str(record)):
        topic = channel.topic.split("/", 2)[-1]
        counts[topic] = counts.get(topic, 0) + 1
        if topic == "scan":
            scan = Scan.decode(message.data)
            lattice.add((scan.angle_min, scan.angle_increment, len(scan.ranges), scan.range_max))
    # The scans and the encoder counts came through the devices, not the simulator's topics.
    assert "sim/scan" not in counts and "sim/wheel_ticks" not in counts
    assert counts["scan"] > 100 and counts["wheel_ticks"] > 500
    lidar = SCENARIO.lidar
    assert lattice == {(lidar.angle_min, lidar.angle_increment, lidar.beams, lidar.range_max)}


def test_emulated_devices_refuse_lockstep(tmp_path):
    out = _antnav_sim(tmp_path, "--emulate-devices", "--lockstep", timeout=60)
    assert out.returncode == 2
    assert "--emulate-devices runs in real time only" in out.stderr
    assert not list(tmp_path.iterdir())  # refused before anything was started or written


def test_sim_service_hosts_the_devices_fed_by_its_world(tmp_path):
    """In process: the simulator's emulated ports answer the serial backends from its world."""
    device_dir = str(tmp_path / "dev")
    ports = device_paths(device_dir)
    bus = MemoryBus()
    svc = SimService(ServiceConfig(service="sim", robot="dev", params={
        "scenario": "default", "emulate_devices": True, "device_dir": device_dir, "start_delay_s": 0.0}),
        bus.transport())
    loop = threading.Thread(target=svc.run, name="sim-loop", daemon=True)
    loop.start()
    robot = SCENARIO.robot
    lidar = motor = None
    try:
        deadline = time.monotonic() + 60.0
        while not (os.path.lexists(ports.lidar) and os.path.lexists(ports.motor)) and time.monotonic() < deadline:
            time.sleep(0.02)
        lidar = RplidarBackend(RplidarParams(SerialParams(ports.lidar, poll_s=0.01), motor="none"))
        lidar.open()
        raw = lidar.read_scan(2.0)
        with svc.world_lock:  # the robot is at rest: the world's sweep is what the device streamed
            expected = svc.core.scan_msg(stamp=1)
        dev = scan_from_raw(raw, _lidar_params(), seq=0, stamp=1)
        assert _same(dev.ranges, expected.ranges, DIST_TOL["standard"]).all()

        motor = RosArduinoBackend(RosArduinoParams(ports.motor, ticks_per_rev=float(robot.ticks_per_rev),
                                                   boot_wait_s=0.0, reply_timeout_s=1.0))
        motor.open()
        motor.set_wheel_speeds(4.0, 4.0)
        q = 2.0 * math.pi * 30.0 / robot.ticks_per_rev
        assert svc.core.wheels == pytest.approx((q * round(4.0 / q), q * round(4.0 / q)), abs=1e-12)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until the world's wheels have turned a little
            with svc.world_lock:
                if svc.core.world.pose[0] > 0.05:
                    break
            time.sleep(0.02)
        left, right = motor.read_encoders()
        with svc.world_lock:
            world_ticks, x = svc.core.world.ticks(), svc.core.world.pose[0]
        assert 0 < left <= world_ticks[0] and 0 < right <= world_ticks[1]  # counts come from the world
        assert x > 0.05  # and the world's wheels turned
        motor.set_wheel_speeds(0.0, 0.0)
        assert svc.core.wheels == (0.0, 0.0)
    finally:
        for backend in (lidar, motor):
            if backend is not None:
                backend.close()
        svc.stop()
        loop.join(timeout=5.0)
    topics = {key.split("/", 2)[-1] for key, _payload in bus.published}
    assert "sim/state" in topics and not topics & {"sim/scan", "sim/wheel_ticks"}
    assert not os.path.lexists(ports.lidar) and not os.path.lexists(ports.motor)  # teardown unplugged them


def test_emulated_devices_profile_blocks(tmp_path):
    blocks = stack_params(SCENARIO, emulate_devices=True, device_dir=str(tmp_path))
    ports = device_paths(str(tmp_path))
    assert blocks["sim"]["emulate_devices"] is True and blocks["sim"]["device_dir"] == str(tmp_path)
    assert blocks["lidar"]["backend"] == "rplidar" and blocks["lidar"]["port"] == ports.lidar
    assert blocks["lidar"]["range_max"] == SCENARIO.lidar.range_max and blocks["lidar"]["stamp"] == "start"
    assert blocks["perception"]["pairing"] == "wait"
    motor = blocks["motor"]
    assert (motor["backend"], motor["port"], motor["boot_wait_s"]) == ("serial", ports.motor, 0.0)
    assert motor["ticks_per_rev"] == blocks["odometry"]["ticks_per_rev"] == SCENARIO.robot.ticks_per_rev
    with pytest.raises(ValueError, match="real time only"):
        stack_params(SCENARIO, lockstep=True, emulate_devices=True, device_dir=str(tmp_path))
    with pytest.raises(ValueError, match="real time only"):
        SimParams(lockstep=True, emulate_devices=True, device_dir=str(tmp_path))
