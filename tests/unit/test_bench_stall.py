"""The benchmark's end-of-run rule: no progress towards the goal for a window of simulated time -> ``stalled``."""
from __future__ import annotations

import json
import shlex

import pytest

from antnav.bench import run
from antnav.bench.stall import DEFAULT_STALL_S, STALLED, StallWatch
from antnav.stack.inprocess import run_inprocess


def test_the_window_restarts_only_on_progress_of_at_least_progress_m():
    w = StallWatch(window_s=10.0, progress_m=0.25)
    assert not w.update(0.0, 5.0)  # the first state sets the best
    assert not w.update(9.9, 4.8)  # 0.2 m closer: not progress
    assert w.update(10.0, 4.8)  # 10 s since the best of 5.0 m at 0 s
    w = StallWatch(window_s=10.0, progress_m=0.25)
    w.update(0.0, 5.0)
    assert not w.update(6.0, 4.7)  # 0.3 m closer: the window starts again at 6 s
    assert not w.update(15.9, 6.0)  # moving away is no progress, but the window is not over
    assert w.update(16.0, 6.0)
    assert "10 s" in w.detail() and "4.70 m at 6.0 s" in w.detail()


@pytest.mark.parametrize("window,progress", [(0.0, 0.25), (-1.0, 0.25), (float("inf"), 0.25), (10.0, 0.0), (True, 1.0)])
def test_a_window_or_progress_that_is_not_a_positive_finite_number_is_refused(window, progress):
    with pytest.raises(ValueError, match="positive finite"):
        StallWatch(window, progress)


def test_run_inprocess_ends_at_the_state_stop_names_with_its_reason():
    seen = []

    def stop(state):
        seen.append(state.stamp)
        return "enough" if state.stamp >= 1_000_000_000 else None

    r = run_inprocess("default", planner="astar", stop=stop)
    assert r.summary["reason"] == "enough" and not r.summary["reached"]
    assert [s.stamp for s in r.states] == seen  # stop saw every state, and the run ended at the one it named
    assert r.states[-1].stamp >= 1_000_000_000 > r.states[-2].stamp


def _doc(folder):
    return json.loads((folder / "results.json").read_text())


def test_a_stuck_run_ends_stalled_counted_as_not_reached_and_the_report_says_the_rule(tmp_path):
    # APF sits in the local minimum of l_shape's inner corner from about 7 s on (the time limit is 90 s)
    out = tmp_path / "b"
    assert run.main(["--scenarios", "l_shape", "--planners", "apf", "--stall", "5", "--out", str(out)]) == 0
    doc = _doc(out)
    (rec,) = doc["runs"]
    assert rec["reason"] == STALLED and rec["reached"] is False
    assert rec["time_s"] < 30.0 and "no progress towards the goal for 5 s" in rec["detail"]
    assert "--stall 5" in rec["command"] and doc["stall_s"] == 5.0
    text = (out / "report.md").read_text()
    assert "**Reached: 0 of 1 runs.**" in text and "| stalled |" in text
    assert "after 5 s of simulated time" in text
    # the record's command replays that run alone, and it stalls the same way
    again = tmp_path / "again"
    argv = shlex.split(rec["command"])[3:]
    argv[argv.index("--out") + 1] = str(again)
    assert run.main(argv) == 0
    assert _doc(again)["runs"][0]["trajectory"] == rec["trajectory"]


def test_stall_0_turns_the_rule_off(tmp_path):
    out = tmp_path / "b"
    assert run.main(["--scenarios", "l_shape", "--planners", "apf", "--stall", "0", "--set", "scenario.time_limit_s=12",
                     "--out", str(out)]) == 0
    doc = _doc(out)
    assert doc["runs"][0]["reason"] == "time_limit" and doc["stall_s"] == 0
    assert "off (`--stall 0`)" in (out / "report.md").read_text()


def test_the_default_window_is_the_documented_one():
    assert run.build_parser().parse_args([]).stall == DEFAULT_STALL_S == 40.0


@pytest.mark.parametrize("value", ["-1", "inf", "soon"])
def test_a_bad_stall_is_one_line_and_exit_2(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as exc:
        run.main(["--scenarios", "l_shape", "--stall", value, "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--stall" in err[-1] and "Traceback" not in "\n".join(err)
