"""``antnav paper`` with two runs: the files, their structure, and properties the numbers must have."""
from __future__ import annotations

import json

import pytest

from antnav.gridworld import paper


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert paper.main(["--out", str(out), "--runs", "2", "--json"]) == 0
    return out


def test_files_are_written(outputs):
    for name in ("table2.md", "table3.md", "tables.json", "paths.png"):
        assert (outputs / name).stat().st_size > 0
    assert (outputs / "paths.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    t2 = (outputs / "table2.md").read_text()
    for word in ("Best", "Worst", "Average", "group 1", "group 2", "group 3"):
        assert word in t2
    t3 = (outputs / "table3.md").read_text()
    for label in paper.PLANNERS:
        assert label in t3


def test_json_structure(outputs, capsys):
    doc = json.loads((outputs / "tables.json").read_text())
    assert doc["setup"]["runs"] == 2 and doc["setup"]["cell_size_m"] == 1.5
    assert doc["setup"]["lidar_radius_cells"] == 4
    assert (doc["setup"]["rows"], doc["setup"]["cols"]) == (27, 27)
    assert set(doc["table2"]) == set(paper.GROUPS)
    for group, row in doc["table2"].items():
        assert tuple(row["params"].values()) == paper.GROUPS[group]
        assert len(row["per_run"]) == 2
        assert row["reached"] == sum(r["reached"] for r in row["per_run"])
        for key in ("length_m", "corners"):
            if row["reached"]:
                assert row[key]["best"] <= row[key]["average"] <= row[key]["worst"]
    assert set(doc["table3"]) == set(paper.PLANNERS)


def test_properties_of_the_numbers(outputs):
    doc = json.loads((outputs / "tables.json").read_text())
    optimum = doc["setup"]["full_map_optimum_m"]
    assert optimum > 0
    runs = [r for row in doc["table2"].values() for r in row["per_run"]]
    runs += [r for row in doc["table3"].values() for r in row["per_run"]]
    for r in runs:
        if r["reached"]:
            assert r["length_m"] >= optimum - 1e-6
        else:
            assert r["reason"] in ("collision", "no_subgoal", "no_plan", "step_limit")
        assert r["reason"] != "collision"  # no planner may drive into an obstacle
    rows = doc["table3"]
    assert rows["A*"]["success_rate"] == 1.0
    assert rows["improved ACO (group 2)"]["success_rate"] == 1.0
    for row in rows.values():
        assert row["full_map_optimum_m"] == optimum
        if row["best_length_m"] is not None:
            assert optimum - 1e-6 <= row["best_length_m"] <= row["average_length_m"] + 1e-9
    # A* and APF ignore the rng: their runs are identical.
    for label in ("A*", "APF"):
        first, second = ({k: v for k, v in r.items() if not k.startswith("plan_time")}
                         for r in rows[label]["per_run"])
        assert first == second
