"""`antnav import carmen`: the shared Orebro log (counts, metres, the no-return rule, its time base)
and hand-written logs with every timestamp form of the public logs."""
from __future__ import annotations

import gzip
from fractions import Fraction

import numpy as np
import pytest

from antnav.cli import main as antnav_main
from antnav.importers.carmen import ImporterError
from antnav.importers.cli import choose_time_base, import_carmen
from antnav.messages import Odometry, Scan, decode_any
from antnav.services.common.grid import OCCUPIED
from antnav.services.perception.params import PerceptionParams
from antnav.services.perception.pipeline import build_grid
from antnav.services.runtime.mcapfile import iter_messages, read_metadata, read_summary


def read_back(path) -> dict[str, list]:
    msgs: dict[str, list] = {}
    for channel, message in iter_messages(str(path)):
        msgs.setdefault(channel.topic.split("/", 2)[-1], []).append((message.log_time, decode_any(message.data)))
    return msgs


@pytest.fixture(scope="module")
def imported(shared_data, tmp_path_factory):
    log = shared_data / "carmen" / "orebro-corrected.log.gz"
    out = tmp_path_factory.mktemp("carmen") / "orebro.mcap"
    summary = import_carmen(str(log), str(out), robot="orebro")
    raw = [line.split() for line in gzip.open(log, "rt")]
    return summary, read_back(out), raw, out


def test_counts_match_the_log(imported):
    summary, msgs, raw, _out = imported
    n_laser = sum(1 for f in raw if f and f[0] == "FLASER")
    n_odom = sum(1 for f in raw if f and f[0] == "ODOM")
    assert summary.written["scan"] == len(msgs["scan"]) == n_laser == 237
    # the ODOM lines have no usable time: the odometry comes from the laser lines, one per scan
    assert summary.written["odom"] == len(msgs["odom"]) == n_laser
    assert summary.skipped["ODOM without a usable time (odometry taken from the laser records)"] == n_odom
    assert summary.skipped["NEFF (not a record antnav imports)"] == 237
    assert all(isinstance(m, Scan) for _t, m in msgs["scan"])
    assert all(isinstance(m, Odometry) for _t, m in msgs["odom"])


def test_ranges_are_metres_and_no_returns_are_inf(imported):
    _summary, msgs, raw, _out = imported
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


def test_a_log_without_times_gets_the_stated_file_order_base(imported):
    summary, msgs, raw, out = imported
    # read independently: every laser time of this log is 0, and its ODOM times go back and forth
    laser_times = {(f[-3], f[-1]) for f in raw if f and f[0] == "FLASER"}
    assert laser_times == {("0", "0")}
    odom_times = [float(f[7]) for f in raw if f and f[0] == "ODOM"]
    assert any(b < a for a, b in zip(odom_times, odom_times[1:]))
    assert summary.time_base.startswith("file order")
    meta = read_metadata(str(out), read_summary(str(out)))["antnav"]
    assert meta["time_base"] == "synthetic" and "0.2 s apart" in meta["time_base_detail"]
    scans = [m for _t, m in msgs["scan"]]
    assert [m.stamp for m in scans] == [round((k + 1) * 0.2e9) for k in range(len(scans))]
    # each odometry sample is the pose its laser line carries, at the scan's time
    lasers = [f for f in raw if f and f[0] == "FLASER"]
    for (_t, odom), fields, scan in zip(msgs["odom"], lasers, scans):
        assert odom.stamp == scan.stamp and (odom.x, odom.y, odom.yaw) == tuple(float(v) for v in fields[-6:-3])


def test_perception_builds_grids_from_the_real_scans(imported):
    _summary, msgs, _raw, _out = imported
    params = PerceptionParams(resolution=0.2, max_range=8.0, robot_radius=0.3, safety_distance=0.1)
    occupied = []
    for _t, scan in msgs["scan"][:40]:
        res = build_grid(scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                         (0.0, 0.0, 0.0), params)
        occupied.append(int((res.grid.cells == OCCUPIED).sum()))
        assert res.n_valid + res.n_no_return + res.n_invalid == 181
    assert min(occupied) > 0  # walls of the building are seen in every scan


def flaser(ranges: str, ipc: str, logger: str, pose: str = "1 2 0.5") -> str:
    return f"FLASER 3 {ranges} {pose} {pose} {ipc} host {logger}\n"


def ns(text: str) -> int:
    """Seconds as text -> ns, by exact rational arithmetic (another method than the importer's Decimal)."""
    return round(Fraction(text) * 10**9)


MIXED = (
    "PARAM robot_front_laser_max 10.0 0 host 0\n"
    + flaser("1 2 3", "1.13486e+09", "1134860000.125")
    + "ODOM 1 2 0.5 0.2 0.1 0 0 host 0\n"  # the corrected logs' zero-time ODOM after each laser line
    + flaser("1 2 3", "1.13486e+09", "1134860000.325")
    + "ODOM 1.1 2 0.5 0.2 0.1 0 1.13486e+09 host 1134860000.4\n"
    + "ROBOTLASER1 0 -1.5707963 3.1415926 1.5707963 10 0.01 0 3 1 2 3 0 1 2 0.5 1 2 0.5 0 0 0 0 0 "
      "1.13486e+09 host 1134860000.525\n"
    + "RLASER 3 1 2 3 0 0 0 0 0 0 1.13486e+09 host 1134860000.55\n"
    + "TRUEPOS 1 2 3 1.13486e+09 host 1134860000.6\n"
    + "FLASER 3 1 2\n"  # malformed
    + flaser("1 2 3", "1.13486e+09", "1134860000.725")
)


def test_mixed_formats_and_timestamp_forms(tmp_path):
    log = tmp_path / "mixed.log"
    log.write_text(MIXED)
    out = tmp_path / "mixed.mcap"
    summary = import_carmen(str(log), str(out))
    msgs = read_back(out)
    # the IPC times are printed with 6 digits (all equal); the logger's keep full precision
    assert summary.time_base == "log (logger timestamps)"
    assert [m.stamp for _t, m in msgs["scan"]] == [ns("1134860000.125"), ns("1134860000.325"),
                                                    ns("1134860000.525"), ns("1134860000.725")]
    assert [m.stamp for _t, m in msgs["scan_rear"]] == [ns("1134860000.55")]
    # the zero-time ODOM is skipped; the one with a time is kept at it
    assert [m.stamp for _t, m in msgs["odom"]] == [ns("1134860000.4")]
    assert summary.skipped["ODOM without a usable time"] == 1
    assert summary.skipped["TRUEPOS (not a record antnav imports)"] == 1
    assert summary.skipped["malformed (wrong field count or not a number)"] == 1
    assert summary.malformed_lines == [9]
    # every message is logged at its stamp, in time order
    times = [t for topic in msgs.values() for t, _m in topic]
    assert all(t == m.stamp for topic in msgs.values() for t, m in topic) and sorted(times) == sorted(set(times))


def test_zero_ipc_times_fall_back_to_the_logger_times(tmp_path):
    log = tmp_path / "zero-ipc.log"
    log.write_text(flaser("1 2 3", "0", "100.5") + flaser("1 2 3", "101.25", "0") + flaser("1 2 3", "0", "102"))
    out = tmp_path / "z.mcap"
    summary = import_carmen(str(log), str(out))
    # neither field alone is positive on every record; together they are, and increase
    assert summary.time_base == "log (ipc, or logger where ipc is 0 timestamps)"
    assert [m.stamp for _t, m in read_back(out)["scan"]] == [ns("100.5"), ns("101.25"), ns("102")]


def test_time_base_rule():
    class R:
        def __init__(self, ipc, logger):
            self.ipc_ns, self.logger_ns = ipc, logger

    assert choose_time_base([R(1, 5), R(2, 4)]) == "ipc"
    assert choose_time_base([R(0, 0), R(0, 0)]) is None
    assert choose_time_base([R(3, 0), R(2, 0)]) is None


def test_a_log_of_robotlaser_lines_only_imports(tmp_path):
    line = ("ROBOTLASER1 0 -1.5707963 3.1415926 1.5707963 10 0.01 0 3 1 2 3 0 1 2 0.5 1 2 0.5 0 0 0 0 0 "
            "{t} host {t}\n")
    log = tmp_path / "robotlaser.log"
    log.write_text("".join(line.format(t=f"{1000 + k}.5") for k in range(5)))
    summary = import_carmen(str(log), str(tmp_path / "r.mcap"))
    assert summary.written == {"scan": 5, "odom": 5}


def test_the_command_says_what_is_wrong_in_one_line(tmp_path, capsys):
    not_carmen = tmp_path / "notes.txt"
    not_carmen.write_text("hello\n")
    only_odom = tmp_path / "odom.log"
    only_odom.write_text("ODOM 1 2 0.5 0.2 0.1 0 10 host 10\n")
    for path, words in ((not_carmen, "not a CARMEN log"), (only_odom, "no laser record"),
                        (tmp_path / "missing.log", "cannot open")):
        code = antnav_main(["import", "carmen", str(path), "-o", str(tmp_path / "x.mcap")])
        err = capsys.readouterr().err
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ImporterError):
        import_carmen(str(only_odom), str(tmp_path / "y.mcap"))
