"""`--set STAGE.PARAM=VALUE` and `--compare A B`: parsing, where each stage's value lands, refusals."""
from __future__ import annotations

import pytest

from antnav.bench import settings as st
from antnav.bench.settings import SettingsError, parse_setting, parse_settings
from antnav.services.planner import registry


def test_values_are_read_as_yaml():
    assert parse_setting("subgoal.alpha=2").value == 2
    assert parse_setting("subgoal.alpha=0.5").value == 0.5
    assert parse_setting("perception.pairing=wait").value == "wait"
    assert parse_setting("robot.radius=1e-1").value == pytest.approx(0.1)
    assert parse_setting("episode.start_yaw=null").value is None
    s = parse_setting(" follower.v_max = 0.3 ")
    assert (s.stage, s.param, s.value, s.key) == ("follower", "v_max", 0.3, "follower.v_max")


@pytest.mark.parametrize("text", ["alpha=2", "subgoal=2", "subgoal.alpha", ".alpha=1", "subgoal.=1",
                                  "a.b.c=1", "subgoal.alpha=[1,"])
def test_malformed_settings_are_refused(text):
    with pytest.raises(SettingsError):
        parse_setting(text)


def test_commas_split_settings_but_not_values():
    got = parse_settings("subgoal.alpha=2,lidar.noise_std=0.01, planner.weights=[1, 2]")
    assert [(s.key, s.value) for s in got] == [("subgoal.alpha", 2), ("lidar.noise_std", 0.01),
                                               ("planner.weights", [1, 2])]


def test_compare_variants():
    a, b = st.compare_variants("subgoal.alpha=2", "default")
    assert a.as_dict() == {"subgoal.alpha": 2} and b.settings == () and b.label == "default"
    with pytest.raises(SettingsError):
        st.compare_variants("subgoal.alpha=2", "subgoal.alpha=2")


SCENARIO = {"name": "x", "start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 0},
            "robot": {"v_max": 0.4}, "stack": {"perception": {"resolution": 0.1}}}


def test_stack_settings_land_in_the_scenario_mapping():
    sets = [parse_setting(t) for t in ("subgoal.alpha=2", "perception.safety_distance=0.3", "robot.radius=0.15",
                                       "scenario.time_limit_s=5", "planner.ants=7", "aco.iterations=3")]
    out = st.apply_to_scenario(SCENARIO, "improved_aco", sets)
    assert out["stack"]["subgoal"] == {"alpha": 2}
    assert out["stack"]["perception"] == {"resolution": 0.1, "safety_distance": 0.3}
    assert out["robot"] == {"v_max": 0.4, "radius": 0.15}
    assert out["time_limit_s"] == 5
    # planner.X goes to the planner that has X; NAME.X only to that planner
    assert out["stack"]["planners"] == {"improved_aco": {"ants": 7}}
    assert st.apply_to_scenario(SCENARIO, "aco", sets)["stack"]["planners"] == {"aco": {"ants": 7, "iterations": 3}}
    assert "planners" not in st.apply_to_scenario(SCENARIO, "astar", sets)["stack"]
    assert SCENARIO["stack"] == {"perception": {"resolution": 0.1}}  # the original is left alone


def test_gridworld_settings_are_split_by_stage():
    sets = [parse_setting(t) for t in ("subgoal.beta=2", "episode.max_steps=50", "planner.ants=5",
                                       "improved_aco.zeta=0")]
    assert st.planner_overrides(sets, "improved_aco") == {"ants": 5, "zeta": 0}
    assert st.planner_overrides(sets, "astar") == {}
    assert st.stage_values(sets, "subgoal") == {"beta": 2} and st.stage_values(sets, "episode") == {"max_steps": 50}


def test_check_refuses_stages_the_mode_has_not():
    with pytest.raises(SettingsError, match="no stage 'perception' in gridworld mode"):
        st.check([parse_setting("perception.resolution=0.2")], ["gridworld"], ["astar"])
    with pytest.raises(SettingsError, match="no stage 'episode' in stack mode"):
        st.check([parse_setting("episode.max_steps=3")], ["stack"], ["astar"])
    with pytest.raises(SettingsError, match="none of the planners"):
        st.check([parse_setting("planner.ants=3")], ["stack"], ["astar", "apf"])
    with pytest.raises(SettingsError, match="planner 'bfo' has no parameter 'ants'"):
        st.check([parse_setting("bfo.ants=3")], ["stack"], ["bfo"])
    # a planner parameter that only some chosen planners have is fine
    st.check([parse_setting("planner.ants=3"), parse_setting("subgoal.alpha=1")], ["gridworld", "stack"],
             ["astar", "aco"])


def test_a_planner_the_registry_gains_is_a_stage_too(monkeypatch):
    from importlib.metadata import EntryPoint

    found = dict(registry._entry_points())
    found["astar_copy"] = EntryPoint("astar_copy", "antnav.services.planner.astar:AStar", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "_entry_points", lambda: found)
    st.check([parse_setting("astar_copy.turn_penalty=1")], ["gridworld"], ["astar_copy"])
    assert st.planner_overrides([parse_setting("astar_copy.turn_penalty=1")], "astar_copy") == {"turn_penalty": 1}
