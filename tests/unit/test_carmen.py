"""CARMEN reader on the Orebro log and on small hand-written logs."""
import gzip
import io
import math
from pathlib import Path

import numpy as np
import pytest

from antnav.importers.carmen import CarmenOptions, CarmenReadError, LaserRecord, OdomRecord, parse_carmen

LOG = Path("/work/shared/data/carmen/orebro-corrected.log.gz")
needs_log = pytest.mark.skipif(not LOG.exists(), reason="shared CARMEN log not available")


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


@needs_log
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


@needs_log
def test_orebro_stamps_are_nanoseconds():
    stamps = [r.stamp_ns for r in parse_carmen(LOG) if isinstance(r, OdomRecord)]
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
    assert laser.stamp_ns == 1_700_000_000_123_456_789
    assert laser.odom_pose == (0.1, 0.2, 0.3)
    assert laser.angle_increment == pytest.approx(math.pi / 2)  # 180 degrees over n - 1 = 2 gaps
    assert (odom.x, odom.y, odom.theta, odom.tv, odom.rv) == (1.0, 2.0, 0.5, 0.3, 0.1)
    assert odom.stamp_ns == 12_500_000_000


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
