"""Recordings made by an earlier antnav (recordings/older/) decode with today's contract and
replay stage by stage with 0 mismatches. Their sub-goals were computed with the paper's euclidean
ds, the only one then, which the recording could not state: the sub-goal is replayed with
`--param distance=euclidean`, as recordings/older/README.md says."""
from __future__ import annotations

from pathlib import Path

import pytest

from antnav.messages import decode_any
from antnav.services.runtime.mcapfile import iter_messages
from antnav.tools.stage_replay import run_stage

OLDER = sorted((Path(__file__).resolve().parents[2] / "recordings" / "older").glob("*.mcap"))


def test_there_are_older_recordings():
    assert len(OLDER) >= 2


@pytest.mark.parametrize("clip", OLDER, ids=lambda p: p.stem)
def test_every_message_decodes(clip):
    count = 0
    for _channel, message in iter_messages(str(clip)):
        decode_any(message.data)  # a MessageError fails the test
        count += 1
    assert count > 100


@pytest.mark.parametrize("stage", ["perception", "subgoal", "planner"])
@pytest.mark.parametrize("clip", OLDER, ids=lambda p: p.stem)
def test_every_stage_replays_with_no_mismatch(clip, stage):
    overrides = ["distance=euclidean"] if stage == "subgoal" else []
    report = run_stage(str(clip), stage, overrides=overrides)
    assert report["outputs"] > 0 and report["mismatches"] == 0, report["first_mismatch"]
