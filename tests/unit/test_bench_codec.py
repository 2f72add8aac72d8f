"""`antnav bench codec` with few samples: every figure is measured, and the receive path reaches the handler."""
from __future__ import annotations

import math

from antnav.bench.codec import LABELS, format_text, run_bench


def test_codec_bench_reports_every_figure():
    r = run_bench(samples=5, flush_mb=4)
    assert set(r["us"]) == set(LABELS)
    for name, row in r["us"].items():
        assert math.isfinite(row["warm"]) and 0 < row["warm"] < 10_000, name
        assert math.isfinite(row["flushed"]) and 0 < row["flushed"] < 100_000, name
    # the publish path holds the build and the encode, the receive path holds the decode
    assert r["us"]["build_encode_publish"]["warm"] > r["us"]["encode"]["warm"]
    assert r["us"]["receive_to_handler"]["warm"] > 0.5 * r["us"]["decode"]["warm"]
    assert 2900 < r["scan_bytes"] < 3300
    text = format_text(r)
    assert all(label in text for label in LABELS.values())
