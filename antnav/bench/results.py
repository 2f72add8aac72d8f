"""``results.json`` and its append log ``results.jsonl``: written as runs finish, always readable.

Each finished run is appended to ``results.jsonl`` (one JSON object per line, flushed at once,
after a first line holding the header). ``results.json`` (the header plus ``runs``, the
records) is rewritten at most every few seconds (less often for a large file) and at the end, always as a temporary file
renamed over the old one, so that it is never half written. A run stopped by Ctrl-C writes it
once more before it exits; a run killed outright leaves the log complete and ``results.json``
at most a few seconds behind, and ``load_results`` takes the log's records then (and rewrites
``results.json`` from them).
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

RESULTS = "results.json"
LOG = "results.jsonl"
FORMAT = "antnav-bench-results/1"


class ResultsError(ValueError):
    """A results folder without a readable results.json or results.jsonl."""


def clean(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as plain Python, and NaN / inf as None (valid JSON)."""
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if hasattr(value, "tolist"):  # numpy array or scalar
        return clean(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: Path, doc: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(doc, f, allow_nan=False, separators=(",", ":"))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class ResultsWriter:
    def __init__(self, folder: Path, header: dict, period_s: float = 5.0):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.header = clean({"format": FORMAT, **header})
        self.runs: list[dict] = []
        self.period_s = period_s
        self._log = open(self.folder / LOG, "w", encoding="utf-8")
        self._log.write(json.dumps({"header": self.header}, allow_nan=False) + "\n")
        self._log.flush()
        self._write()

    def add(self, record: dict) -> None:
        record = clean(record)
        self.runs.append(record)
        self._log.write(json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n")
        self._log.flush()
        # At most every period_s, and never more than 5 % of the time for a large file.
        if time.monotonic() - self._last >= max(self.period_s, 20.0 * self._cost):
            self._write()

    def close(self, **final) -> None:
        self.header.update(clean(final))
        self._write()
        self._log.close()

    def _write(self) -> None:
        t0 = time.monotonic()
        write_json_atomic(self.folder / RESULTS, {**self.header, "runs": self.runs})
        self._last = time.monotonic()
        self._cost = self._last - t0


def _read_log(path: Path) -> dict | None:
    if not path.is_file():
        return None
    header, runs = None, []
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:  # the line being written when the run was killed
                break
            if header is None:
                header = obj.get("header") if isinstance(obj, dict) else None
                if header is None:
                    return None
            else:
                runs.append(obj)
    return None if header is None else {**header, "runs": runs}


def load_results(folder: str | Path) -> dict:
    """The results of a run folder; the log's records when it holds more (a run killed outright)."""
    folder = Path(folder)
    doc = None
    path = folder / RESULTS
    if path.is_file():
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            doc = None
    log = _read_log(folder / LOG)
    if log is not None and (doc is None or len(log["runs"]) > len(doc.get("runs", []))):
        doc = log
        write_json_atomic(path, doc)
    if isinstance(doc, dict) and not doc.get("finished_at") and not doc.get("interrupted"):
        doc["interrupted"] = True  # a run killed outright: it never wrote its end
        write_json_atomic(path, doc)
    if doc is None:
        raise ResultsError(f"{folder}: no readable {RESULTS} or {LOG}")
    if not isinstance(doc.get("runs"), list):
        raise ResultsError(f"{path}: no list of runs")
    return doc
