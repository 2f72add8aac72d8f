"""``--check`` of the timing benches: the exit code says whether every target was met.

Each bench turns its measured figures into verdicts, ``{target: True | False | None}`` (None: not
measured in this run, e.g. the recorder steps of ``bench transport --steps ""``), with a pure
function of the figures and the targets; ``exit_code`` prints one line per missed target on
stderr and returns 1 when any was missed, else 0. Without ``--check`` the benches exit 0 and
only print their figures.
"""
from __future__ import annotations

import sys
from typing import Mapping


def exit_code(verdicts: Mapping[str, bool | None], prog: str, out=None) -> int:
    out = sys.stderr if out is None else out
    missed = [name for name, met in verdicts.items() if met is False]
    for name in missed:
        print(f"{prog}: target missed: {name}", file=out)
    return 1 if missed else 0
