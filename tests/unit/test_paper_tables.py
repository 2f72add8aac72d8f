"""``antnav paper`` (the paper preset of ``antnav bench run``) with two runs: files, tables, claims."""
from __future__ import annotations

import json
import re

import pytest

from antnav.bench import report
from antnav.gridworld import paper

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    capture = out / "stdout.json"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert paper.main(["--out", str(out), "--runs", "2", "--json"]) == 0
    capture.write_text(buf.getvalue())
    return out


def _doc(outputs):
    return json.loads((outputs / "stdout.json").read_text())


def test_files_are_the_benchmarks_own(outputs):
    for name in ("results.json", "report.md", "trajectories-paper40-gridworld.png", "distance-paper40-gridworld.png",
                 "convergence.png", "success_length.png"):
        assert (outputs / name).stat().st_size > 0, name
        if name.endswith(".png"):
            assert (outputs / name).read_bytes()[:8] == PNG
    text = (outputs / "report.md").read_text()
    assert "## The paper's tables beside ours" in text
    for word in ("Best", "Worst", "Average", "group 1", "group 2", "group 3", "Claims of the paper"):
        assert word in text
    for label in paper.PLANNERS:
        assert label in text
    # the report, paper section included, comes from results.json alone
    (outputs / "report.md").unlink()
    assert report.main([str(outputs)]) == 0
    assert (outputs / "report.md").read_text() == text


def test_table_structure_and_the_papers_numbers_beside(outputs):
    doc = _doc(outputs)
    assert doc["seeds"] == [0, 1] and doc["modes"] == ["gridworld"]
    assert set(doc["table2"]) == set(paper.GROUPS)
    for group, row in doc["table2"].items():
        assert tuple(row["params"].values()) == paper.GROUPS[group]
        assert row["runs"] == 2 and 0 <= row["reached"] <= 2
        assert row["paper"] == json.loads(json.dumps(paper.PAPER_TABLE2[group]))
        for key in ("length_m", "corners"):
            if row["reached"]:
                assert row[key]["best"] <= row[key]["average"] <= row[key]["worst"]
    assert set(doc["table3"]) == set(paper.PLANNERS)
    for row in doc["table3"].values():
        assert (row["paper"] is None) == (row["planner"] not in paper.PAPER_TABLE3)
    assert len(doc["claims"]) == 9 and all(c["holds"] in (True, False, None) for c in doc["claims"])


def test_properties_of_the_numbers(outputs):
    results = json.loads((outputs / "results.json").read_text())
    optimum = _doc(outputs)["table3"]["A* (not in the paper)"]["full_map_optimum_m"]
    assert optimum == pytest.approx(58.97, abs=0.01)
    for r in results["runs"]:
        assert r["settings"]["subgoal.distance"] == "euclidean"  # the paper's ds, not antnav's default
        assert r["optimal_length_m"] == optimum
        if r["reached"]:
            assert r["path_length_m"] >= optimum - 1e-6
        else:
            assert r["reason"] in ("no_subgoal", "no_plan", "step_limit")
        assert r["collisions"] == 0  # no planner may drive into an obstacle
    rows = _doc(outputs)["table3"]
    assert rows["A* (not in the paper)"]["success_rate"] == 1.0
    assert rows["improved ACO (proposed)"]["success_rate"] == 1.0
    # A* and APF ignore the rng: their runs are identical
    for name in ("astar", "apf"):
        first, second = (r for r in results["runs"] if r["planner"] == name)
        assert first["trajectory"] == second["trajectory"] and first["seed"] != second["seed"]


def _fake(planner, group, length, corners, steps, reached=True, to_best=None):
    conv = None if to_best is None else {"iterations": 2, "plans": 1, "found": [1, 1], "ratio_sum": [1.0, 1.0],
                                          "iterations_to_best": to_best}
    return {"planner": planner, "variant": group, "reached": reached, "path_length_m": length, "corners": corners,
            "steps": steps, "time_s": None, "plan_ms": [0.1], "optimal_length_m": 50.0, "reason": "reached",
            "detail": "", "convergence": conv}


def test_claims_follow_the_numbers():
    good = [_fake("improved_aco", "group 1", 80, 30, 60), _fake("improved_aco", "group 2", 70, 20, 50, to_best=2.0),
            _fake("improved_aco", "group 3", 90, 40, 70), _fake("aco", "group 2", 75, 25, 55, to_best=5.0),
            _fake("apf", "group 2", 78, 26, 56), _fake("bfo", "group 2", 76, 24, 54),
            _fake("astar", "group 2", 60, 10, 40)]
    verdicts = [c["holds"] for c in paper.claims({"runs": good, "modes": ["gridworld"]})]
    assert verdicts == [True] * 9  # A* is not one of the paper's methods: its shorter path does not count
    bad = [dict(r) for r in good]
    bad[1].update(path_length_m=85, corners=35, steps=80, reached=False)  # group 2 never reaches the goal
    verdicts = [c["holds"] for c in paper.claims({"runs": bad, "modes": ["gridworld"]})]
    # the convergence of its plans does not depend on reaching the goal; global convergence does
    assert verdicts == [None, None, True, None, None, None, None, True, False]


def test_the_papers_numbers_are_its_tables(shared_data):
    tex_files = list((shared_data.parent / "paper").glob("*.tex"))
    if not tex_files:
        pytest.skip("the paper's source is not beside the data")
    tex = tex_files[0].read_text()

    def row(label):
        line = next(ln for ln in tex.splitlines() if re.match(rf"\s*{label}\s*&", ln))
        return [float(v) for v in re.findall(r"\d+(?:\.\d+)?", line.split("&", 1)[1])]

    for i, key in enumerate(("Best", "Worst", "Average")):
        values = row(key)
        for g, group in enumerate(paper.GROUPS):
            assert paper.PAPER_TABLE2[group]["length_m"][i] == values[2 * g]
            assert paper.PAPER_TABLE2[group]["corners"][i] == values[2 * g + 1]
    for label, name in (("Proposed method", "improved_aco"), ("APF", "apf"), ("BFO", "bfo")):
        assert list(paper.PAPER_TABLE3[name]) == row(label)
    conventional = re.search(r"Conventional\\\\ ACO\\end\{tabular\} & ([\d.]+)\s*& ([\d.]+)\s*& ([\d.]+)", tex)
    assert list(paper.PAPER_TABLE3["aco"]) == [float(v) for v in conventional.groups()]
