"""`antnav bench codec` with few samples: every figure is measured and reported (what the figures
are is the bench's output, not a test: timings are not compared here)."""
from __future__ import annotations

import math

from antnav.bench.codec import LABELS, format_text, run_bench


def test_codec_bench_reports_every_figure():
    r = run_bench(samples=5, flush_mb=4)
    assert set(r["us"]) == set(LABELS)
    for name, row in r["us"].items():
        assert math.isfinite(row["warm"]) and row["warm"] > 0, name
        assert math.isfinite(row["flushed"]) and row["flushed"] > 0, name
    assert r["scan_bytes"] > 720 * 4  # the ranges travel as raw float32
    text = format_text(r)
    assert all(label in text for label in LABELS.values())
