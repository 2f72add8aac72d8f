"""`antnav import carmen` on the shared Orebro log: counts, metres, the no-return rule, the time base."""
from __future__ import annotations

import gzip

import numpy as np
import pytest

from antnav.messages import Odometry, Scan, decode_any
from antnav.importers.cli import import_carmen, usable_stamps
from antnav.services.perception.params import PerceptionParams
from antnav.services.perception.pipeline import build_grid
from antnav.services.common.grid import OCCUPIED
from antnav.services.runtime.mcapfile import iter_messages


@pytest.fixture(scope="module")
def imported(shared_data, tmp_path_factory):
    log = shared_data / "carmen" / "orebro-corrected.log.gz"
    out = tmp_path_factory.mktemp("carmen") / "orebro.mcap"
    counts = import_carmen(str(log), str(out), robot="orebro")
    msgs = {"scan": [], "odom": []}
    for channel, message in iter_messages(str(out)):
        msgs[channel.topic.rsplit("/", 1)[-1]].append((message.log_time, decode_any(message.data)))
    raw = [line.split() for line in gzip.open(log, "rt")]
    return counts, msgs, raw


def test_counts_match_the_log(imported):
    counts, msgs, raw = imported
    n_laser = sum(1 for f in raw if f and f[0] == "FLASER")
    n_odom = sum(1 for f in raw if f and f[0] == "ODOM")
    assert counts["scans"] == len(msgs["scan"]) == n_laser == 237
    assert counts["odometry"] == len(msgs["odom"]) == n_odom == 255
    assert all(isinstance(m, Scan) for _t, m in msgs["scan"])
    assert all(isinstance(m, Odometry) for _t, m in msgs["odom"])


def test_ranges_are_metres_and_no_returns_are_inf(imported):
    _counts, msgs, raw = imported
    lasers = [f for f in raw if f and f[0] == "FLASER"]
    for (_t, scan), fields in zip(msgs["scan"], lasers):
        n = int(fields[1])
        values = np.array([float(v) for v in fields[2:2 + n]])
        assert scan.ranges.shape == (n,) == (181,)
        # a 180-degree fan centred forward, counter-clockwise
        assert scan.angle_min == pytest.approx(-np.pi / 2)
        assert scan.angle_min + (n - 1) * scan.angle_increment == pytest.approx(np.pi / 2)
        no_return = values >= 32.759  # the SICK's error / overflow codes just below 32.767 m
        assert np.all(np.isinf(scan.ranges[no_return]))
        np.testing.assert_allclose(scan.ranges[~no_return], values[~no_return], rtol=1e-6)
    all_r = np.concatenate([s.ranges for _t, s in msgs["scan"]])
    finite = all_r[np.isfinite(all_r)]
    assert np.isinf(all_r).sum() == 968  # the log's code readings
    assert 0.0 < np.median(finite) < 20.0 and finite.max() < 32.7  # metres, indoor


def test_zeroed_log_times_are_replaced_by_file_order(imported):
    counts, msgs, _raw = imported
    assert counts["time_base"].startswith("file order")
    times = sorted([t for t, _m in msgs["scan"]] + [t for t, _m in msgs["odom"]])
    assert times[0] > 0 and len(set(times)) == len(times)
    assert all(m.stamp == t for t, m in msgs["scan"])


def test_usable_stamps_rule():
    class R:
        def __init__(self, s):
            self.stamp_ns = s

    assert usable_stamps([R(1), R(2), R(2), R(5)])
    assert not usable_stamps([R(0), R(2)])
    assert not usable_stamps([R(3), R(2)])


def test_perception_builds_grids_from_the_real_scans(imported):
    _counts, msgs, _raw = imported
    params = PerceptionParams(resolution=0.2, max_range=8.0, robot_radius=0.3, safety_distance=0.1)
    occupied = []
    for _t, scan in msgs["scan"][:40]:
        res = build_grid(scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                         (0.0, 0.0, 0.0), params)
        occupied.append(int((res.grid.cells == OCCUPIED).sum()))
        assert res.n_valid + res.n_no_return + res.n_invalid == 181
    assert min(occupied) > 0  # walls of the building are seen in every scan
