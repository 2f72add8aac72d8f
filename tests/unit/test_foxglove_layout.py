"""The shipped Foxglove layout names only channels and fields that antnav gives the viewer."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from antnav.foxglove.export import export_foxglove
from antnav.foxglove.goals import GOAL_TOPIC
from antnav.foxglove.service import HEALTH_SCHEMA, HEALTH_TOPIC
from tests.foxglove_util import read_mcap

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = json.loads((ROOT / "deploy" / "foxglove" / "antnav.json").read_text())


@pytest.fixture(scope="module")
def channels(tmp_path_factory):
    """Foxglove topic -> (schema name, schema) of an exported golden clip, plus the bridge's health table."""
    out = tmp_path_factory.mktemp("layout") / "clip.mcap"
    export_foxglove(str(ROOT / "recordings" / "default-realtime.mcap"), str(out))
    found = {c.topic: (s.name, s.data) for s, c, _m in read_mcap(str(out))}
    found[HEALTH_TOPIC] = (HEALTH_SCHEMA.name, HEALTH_SCHEMA.data)
    return found


def panels(kind: str) -> list[dict]:
    return [cfg for key, cfg in LAYOUT["configById"].items() if key.split("!")[0] == kind]


def field_of(channels, path: str) -> dict:
    """The JSON Schema of the field a message path like /antnav/path.plan_time_us names."""
    topic, _, field = path.partition(".")
    name, schema = channels[topic]
    node = json.loads(schema)
    for part in field.split("."):
        node = node["items"] if node.get("type") == "array" else node
        node = node["properties"][part]
    return node


def test_the_layout_has_the_panels_the_readme_promises():
    kinds = sorted(key.split("!")[0] for key in LAYOUT["configById"])
    assert kinds == ["3D", "Plot", "Plot", "RosOut", "Table"]
    named = json.dumps(LAYOUT["layout"])
    assert all(key in named for key in LAYOUT["configById"])  # every panel is placed


def test_the_3d_panel_draws_antnav_channels_in_the_odom_frame(channels):
    (panel,) = panels("3D")
    assert panel["followTf"] == "odom"
    visible = {t for t, cfg in panel["topics"].items() if cfg.get("visible")}
    assert {"/scan", "/grid", "/map", "/path", "/subgoal", "/goal", "/pose"} <= visible
    assert set(panel["topics"]) <= set(channels)
    assert channels["/scan"][0] == "foxglove.LaserScan" and channels["/grid"][0] == "foxglove.Grid" == channels["/map"][0]
    assert panel["publish"]["poseTopic"] == GOAL_TOPIC  # the pose tool sends goals the bridge accepts


def test_plots_log_and_table_name_existing_fields(channels):
    plotted = [p["value"] for cfg in panels("Plot") for p in cfg["paths"]]
    assert plotted == ["/antnav/sim/state.distance_to_goal", "/antnav/path.plan_time_us"]
    for path in plotted:
        assert field_of(channels, path)["type"] in ("number", "integer")
    (log,) = panels("RosOut")
    assert channels[log["topicToRender"]][0] == "foxglove.Log"
    (table,) = panels("Table")
    assert field_of(channels, table["topicPath"])["type"] == "array"


def test_the_benchmark_viewer_watches_what_the_layout_shows():
    from antnav.bench.foxglove import LAYOUT_CHANNELS

    (panel,) = panels("3D")
    shown = {t for t, cfg in panel["topics"].items() if cfg.get("visible")} | {"/tf"}  # the 3D panel's frames
    shown |= {p["value"].split(".")[0] for cfg in panels("Plot") for p in cfg["paths"]}
    shown |= {panels("RosOut")[0]["topicToRender"], panels("Table")[0]["topicPath"].split(".")[0]}
    assert set(LAYOUT_CHANNELS) == shown
