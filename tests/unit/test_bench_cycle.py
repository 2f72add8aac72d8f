"""``antnav bench cycle --json`` prints one object with every stage's figures (timings not judged)."""
from __future__ import annotations

import json

from antnav.bench import cycle


def test_json_report_fields(capsys):
    assert cycle.main(["--grid", "9", "--cycles", "12", "--ants", "5", "--iters", "4", "--json", "--no-pin"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert (report["grid"], report["ants"], report["iters"], report["cycles"]) == (9, 5, 4, 12)
    assert set(report["stages"]) == {"perception", "subgoal", "planner", "total"}
    for stage in report["stages"].values():
        assert 0 < stage["p50_ms"] <= stage["p99_ms"] <= stage["max_ms"]
    assert sum(report["statuses"].values()) == 12
    assert 0 <= report["plan_ok"] <= 12
    assert report["targets"]["p50_ms"] == 1.0 and isinstance(report["targets"]["met"], bool)


def test_text_report_and_grid_without_target(capsys):
    assert cycle.main(["--grid", "11", "--cycles", "5", "--ants", "3", "--iters", "2", "--no-pin"]) == 0
    text = capsys.readouterr().out
    assert "total" in text and "none defined" in text


def test_scans_are_seeded():
    a = cycle.make_cycles(3, seed=4)
    b = cycle.make_cycles(3, seed=4)
    c = cycle.make_cycles(3, seed=5)
    assert all((ra == rb).all() and pa == pb for (ra, pa, _), (rb, pb, _) in zip(a, b))
    assert any(pa != pc for (_, pa, _), (_, pc, _) in zip(a, c))
    ranges = a[0][0]
    assert ranges.dtype.name == "float32" and ranges.shape == (cycle.N_BEAMS,)
