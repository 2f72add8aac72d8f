"""Write `<clip>.expected.json` beside each golden clip: what each stage must reproduce from it."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from antnav.tools.stage_replay import STAGES, run_stage


def expected_for(clip: str) -> dict:
    out = {}
    for stage in STAGES:
        report = run_stage(clip, stage)
        if not report["ok"]:
            raise SystemExit(f"{clip}: stage {stage} does not replay cleanly: {report['first_mismatch']}")
        out[stage] = {"outputs": report["outputs"]}
    return out


def main(paths: list[str]) -> int:
    for clip in paths:
        data = expected_for(clip)
        Path(clip).with_suffix(".expected.json").write_text(json.dumps(data, indent=2) + "\n")
        print(clip, data)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
