"""CARMEN reader on the Orebro log and on small hand-written logs."""
import gzip
import io
import math

import numpy as np
import pytest

from antnav.importers.carmen import (
    CarmenFormatError,
    CarmenOptions,
    CarmenReadError,
    LaserRecord,
    OdomRecord,
    parse_carmen,
)
from tests.conftest import shared_data_dir

LOG = shared_data_dir() / "carmen" / "orebro-corrected.log.gz"


def _count_independently():
    """Count line types and raw values straight from the decompressed text."""
    counts = {}
    values = []
    with gzip.open(LOG, "rt") as f:
        for line in f:
            head = line.split(" ", 1)[0].strip()
            counts[head] = counts.get(head, 0) + 1
            if head == "FLASER":
                parts = line.split()
                values.extend(float(v) for v in parts[2:2 + int(parts[1])])
    return counts, np.array(values)


def test_orebro_counts_ranges_and_no_return():
    counts, values = _count_independently()
    reader = parse_carmen(LOG)
    recs = list(reader)
    lasers = [r for r in recs if isinstance(r, LaserRecord)]
    odoms = [r for r in recs if isinstance(r, OdomRecord)]
    assert len(lasers) == counts["FLASER"] == reader.counts["FLASER"]
    assert len(odoms) == counts["ODOM"] == reader.counts["ODOM"]
    assert reader.counts["malformed"] == 0
    assert reader.counts["skipped"] == sum(v for k, v in counts.items() if k not in ("FLASER", "ODOM"))
    assert reader.skipped_types == {"NEFF": counts["NEFF"]}
    ranges = np.concatenate([r.ranges for r in lasers])
    assert ranges.dtype == np.float32 and len(ranges) == len(values)
    finite = np.isfinite(ranges)
    # Metres: a building's interior, nothing beyond the SICK's 32 m mode.
    assert 0.1 < ranges[finite].min() and ranges[finite].max() < 32.7
    # The SICK codes 32.759..32.767 are exactly the no-return readings.
    codes = values >= 32.7585
    assert codes.sum() == (~finite).sum() == reader.counts["no_return"] > 0
    np.testing.assert_allclose(ranges[finite], values[~codes], rtol=1e-6)
    first = lasers[0]
    assert len(first.ranges) == 181
    assert first.angle_min == pytest.approx(-math.pi / 2)
    assert first.angle_increment == pytest.approx(math.radians(1.0))
    assert first.angles[-1] == pytest.approx(math.pi / 2, abs=1e-6)


def test_orebro_stamps_are_nanoseconds():
    stamps = [r.ipc_ns for r in parse_carmen(LOG) if isinstance(r, OdomRecord)]
    assert all(isinstance(s, int) for s in stamps)
    with gzip.open(LOG, "rt") as f:
        second_odom = [ln for ln in f if ln.startswith("ODOM")][1].split()
    assert stamps[1] == round(float(second_odom[7]) * 1e9)


def _write(tmp_path, text, compress):
    p = tmp_path / ("log.gz" if compress else "log.txt")
    data = text.encode()
    p.write_bytes(gzip.compress(data) if compress else data)
    return p


SMALL = (
    "# a comment\n"
    "PARAM robot_front_laser_max 4.0 0 host 0\n"
    "FLASER 3 1.0 4.0 2.5 0 0 0 0.1 0.2 0.3 1700000000.123456789 host 1700000000.2\n"
    "FLASER 3 1.0 2.0 0 0 0 0 0 0 1.0 host 1.0\n"  # two ranges for n = 3: malformed
    "ODOM 1 2 0.5 0.3 0.1 0 12.5 host 12.6\n"
    "ODOM 1 2 x 0.3 0.1 0 12.5 host 12.6\n"  # not a number: malformed
)


@pytest.mark.parametrize("compress", [False, True])
def test_small_log_plain_and_gzip(tmp_path, compress):
    reader = parse_carmen(_write(tmp_path, SMALL, compress))
    recs = list(reader)
    assert reader.counts["malformed"] == 2 and reader.counts["skipped"] == 1
    laser, odom = recs
    # PARAM says 4 m: 4.0 is no return, 2.5 is kept.
    np.testing.assert_array_equal(laser.ranges, np.array([1.0, np.inf, 2.5], np.float32))
    assert laser.ipc_ns == 1_700_000_000_123_456_789 and laser.logger_ns == 1_700_000_000_200_000_000
    assert laser.odom_pose == (0.1, 0.2, 0.3)
    assert laser.angle_increment == pytest.approx(math.pi / 2)  # 180 degrees over n - 1 = 2 gaps
    assert (odom.x, odom.y, odom.theta, odom.tv, odom.rv) == (1.0, 2.0, 0.5, 0.3, 0.1)
    assert odom.ipc_ns == 12_500_000_000 and odom.logger_ns == 12_600_000_000
    assert reader.malformed_lines == [4, 6]


def test_explicit_max_range_overrides_param():
    reader = parse_carmen(io.BytesIO(SMALL.encode()), CarmenOptions(max_range=2.0))
    laser = next(r for r in reader if isinstance(r, LaserRecord))
    np.testing.assert_array_equal(laser.ranges, np.array([1.0, np.inf, np.inf], np.float32))


def test_unreadable_file_raises_typed_error(tmp_path):
    with pytest.raises(CarmenReadError):
        parse_carmen(tmp_path / "missing.log")
    bad = tmp_path / "bad.gz"
    bad.write_bytes(gzip.compress(SMALL.encode() * 50)[:-30])  # truncated stream
    with pytest.raises(CarmenReadError):
        list(parse_carmen(bad))


ROBOTLASER = (
    # type start fov res max acc rem n r1 r2 r3 m laser pose, robot pose, tv rv fsafe ssafe axis, times
    "ROBOTLASER1 0 -1.5707963 3.1415926 1.5707963 3.5 0.01 0 3 1.0 3.5 2.0 0 "
    "1 2 0.5 1.1 2.1 0.6 0.2 0.1 0.5 0.3 0.2 1.2e+09 host 1200000000.25\n"
    "RLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 1.5 host 1.6\n"
    "RAWLASER1 3 1 2 3\n"
    "ROBOTLASER1 0 -1.57 3.14 1.57 3.5 0.01 0 3 1.0 2.0\n"  # cut short: malformed
)


def test_robotlaser_and_rear_laser_records(tmp_path):
    reader = parse_carmen(_write(tmp_path, ROBOTLASER, False))
    front, rear = list(reader)
    assert front.laser == "front" and rear.laser == "rear"
    # ROBOTLASER1 states its own start angle, resolution and maximum range
    assert front.angle_min == pytest.approx(-math.pi / 2, abs=1e-6)
    assert front.angle_increment == pytest.approx(math.pi / 2, abs=1e-6)
    np.testing.assert_array_equal(front.ranges, np.array([1.0, np.inf, 2.0], np.float32))
    assert front.pose == (1.0, 2.0, 0.5) and front.odom_pose == (1.1, 2.1, 0.6)
    assert front.ipc_ns == 1_200_000_000_000_000_000 and front.logger_ns == 1_200_000_000_250_000_000
    # the rear laser looks backwards: its first beam points at pi - fov / 2
    assert rear.angle_min == pytest.approx(math.pi / 2)
    assert reader.counts["ROBOTLASER1"] == 1 and reader.counts["RLASER"] == 1
    assert reader.skipped_types == {"RAWLASER1": 1} and reader.malformed_lines == [4]


def test_a_file_that_is_not_carmen_is_refused(tmp_path):
    not_carmen = tmp_path / "notes.txt"
    not_carmen.write_text("hello world\nthis is not a laser log\n")
    with pytest.raises(CarmenFormatError, match="not a CARMEN log"):
        list(parse_carmen(not_carmen))
