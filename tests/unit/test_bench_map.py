"""``antnav bench map`` (timing): every run's figures and which targets each met."""
from __future__ import annotations

from antnav.bench import map as bench_map


def test_runs_report_each_run_and_how_many_met():
    r = bench_map.run(scans=3, fields=2, pin=False, runs=2)
    assert len(r["runs"]) == 2 and r["stages"] == r["runs"][0]["stages"]
    for run in r["runs"]:
        assert run["field_region_cells"] == [bench_map.WINDOW, bench_map.WINDOW]  # the whole window
        assert run["beams"] == 720 and run["robots_with_a_way"] <= 2
        for key, target in bench_map.TARGETS_MS.items():
            assert run["targets"][key]["cpu_met"] == (run["stages"][key]["cpu_p50_ms"] <= target)
    text = bench_map._report(r)
    assert "run 2: update" in text
    met = sum(run["targets"]["field"]["cpu_met"] for run in r["runs"])
    assert f"target field cpu p50 <= 5.0 ms met in {met} of 2 runs" in text


def test_bad_counts_are_one_line_and_exit_2(capsys):
    assert bench_map.main(["--runs", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--runs" in err
