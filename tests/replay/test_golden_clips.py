"""Golden replay: each stage, re-run on the inputs of a committed clip, reproduces the clip's outputs."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from antnav.tools.stage_replay import STAGES, run_stage

CLIPS = sorted((Path(__file__).resolve().parents[2] / "recordings").glob("*.mcap"))


def test_there_are_clips():
    assert len(CLIPS) >= 3


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("clip", CLIPS, ids=lambda p: p.stem)
def test_stage_reproduces_the_clip(clip, stage):
    expected = json.loads(clip.with_suffix(".expected.json").read_text())[stage]
    report = run_stage(str(clip), stage)
    assert report["mismatches"] == 0, report["first_mismatch"]
    assert report["outputs"] == expected["outputs"] > 0
