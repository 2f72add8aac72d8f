"""`antnav bench transport` with small counts: every figure is there and consistent with the others."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_quick_bench_reports_latencies_ratio_and_recorder_steps():
    res = subprocess.run([sys.executable, "-m", "antnav.bench.transport", "--json", "--count", "40", "--rate", "200",
                          "--rounds", "1", "--steps", "400", "--step-seconds", "0.5"],
                         cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert res.returncode == 0, res.stderr[-3000:]
    r = json.loads(res.stdout)
    assert r["beams"] == 720 and 2900 < r["scan_bytes"] < 3300  # 720 float32 ranges plus the map
    for kind in ("antnav", "raw"):
        row = r[kind]
        assert row["count"] == 40
        assert 0 < row["p50_ms"] <= row["p99_ms"] <= row["max_ms"] < 1000
        assert row["mean_ms"] > 0
    assert math.isclose(r["ratio_p50"], r["antnav"]["p50_ms"] / r["raw"]["p50_ms"])
    assert math.isclose(r["ratio_p99"], r["antnav"]["p99_ms"] / r["raw"]["p99_ms"])
    (step,) = r["recorder"]["steps"]
    assert step["offered_hz"] == 400 and step["sent"] == 200
    assert step["written"] == step["sent"] and step["lost"] == 0  # 400 scans/s is far below the limit
    # (the recorder also writes the services' parameters, Events "params")
    assert r["recorder"]["dropped"] == 0 and r["recorder"]["written"] >= 200
    assert step["sustained"] and r["recorder"]["max_sustained_hz"] == 400
    assert r["targets"]["ratio_p50_met"] == (r["ratio_p50"] <= r["targets"]["ratio_p50_max"])
    assert r["targets"]["recorder_met"] is False  # 400 < 2000: only the full steps can meet it
