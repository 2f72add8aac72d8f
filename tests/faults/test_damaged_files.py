"""Every tool on every kind of damaged file: one line on stderr, no traceback, the right exit code.

Tools: info (plain, --json, --check), recover, clip, plot, replay --stage, replay (republishing,
as a program on loopback), and the `antnav sim` summary. Files: missing, empty, a folder, text, cut
inside the magic (none of which can be read: exit code 2); bytes flipped inside chunks and a
damaged metadata record (read around the damage, which is said on one line: exit code 1); cut in
the middle as a killed writer leaves it (read up to the cut, noted on one line: exit code 0).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from antnav.services.runtime.mcapfile import McapFileError
from antnav.stack.summary import run_summary

from .cliutil import assert_one_line_error, call_cli, left_behind, new_marker, run_cli

UNREADABLE = ("missing", "empty", "folder", "text", "magic_cut")
DAMAGED = ("flipped", "metadata")


def tool_argvs(path: str, tmp: Path) -> dict[str, list[str]]:
    return {
        "info": ["info", path], "info --json": ["info", path, "--json"], "info --check": ["info", path, "--check"],
        "recover": ["recover", path, str(tmp / "recovered.mcap")],
        "clip": ["clip", path, str(tmp / "clip.mcap")],
        "plot": ["plot", path, "-o", str(tmp / "plot.png")],
        "replay --stage": ["replay", path, "--stage", "perception"],
    }


@pytest.mark.parametrize("kind", UNREADABLE)
def test_a_file_that_cannot_be_read_is_one_line_and_exit_code_2(files, kind, tmp_path):
    for tool, argv in tool_argvs(files[kind], tmp_path).items():
        code, _out, err = call_cli(*argv)
        assert_one_line_error(err, code, 2)
        assert Path(files[kind]).name in err or "IN" in err, (tool, err)
    assert not (tmp_path / "recovered.mcap").exists() and not (tmp_path / "plot.png").exists()
    with pytest.raises(McapFileError):
        run_summary(files[kind], "sim")


@pytest.mark.parametrize("kind", DAMAGED)
def test_a_damaged_file_is_read_around_the_damage_said_on_one_line_and_exit_code_1(files, kind, tmp_path):
    for tool, argv in tool_argvs(files[kind], tmp_path).items():
        if tool == "info --check":
            continue  # (it adds payload checks to the same verdict)
        if kind == "metadata" and tool in ("plot", "replay --stage"):
            continue  # plot reads no metadata; stage replay's parameters are in the damaged profile text
        code, out, err = call_cli(*argv)
        assert_one_line_error(err, code, 1)
        assert "damaged" in err, (tool, err)
    assert (tmp_path / "recovered.mcap").stat().st_size > 1000 and (tmp_path / "clip.mcap").stat().st_size > 1000
    if kind == "flipped":
        assert (tmp_path / "plot.png").stat().st_size > 1000
    summary = run_summary(files[kind], "sim")
    assert summary["cycles"] > 0


def test_a_file_cut_short_is_read_up_to_the_cut(files, tmp_path):
    for tool, argv in tool_argvs(files["truncated"], tmp_path).items():
        code, out, err = call_cli(*argv)
        assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, (tool, err)
        if tool != "replay --stage":  # (its verdict is on the outputs it can check)
            assert code == 0, (tool, code, err)
    assert run_summary(files["truncated"], "sim")["cycles"] > 0


@pytest.mark.parametrize("kind,code", [("missing", 2), ("flipped", 1), ("truncated", 0)])
def test_republishing_a_damaged_file(files, kind, code):
    marker = new_marker()
    res = run_cli("replay", files[kind], "--max-speed", "--multicast", "off", "--listen", "tcp/127.0.0.1:0",
                  "--robot", "damaged", marker=marker)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in res.stderr and len(lines) <= 1, res.stderr
    assert res.returncode == code, res.stderr
    assert not left_behind(marker)


def test_a_closed_pipe_is_one_line_not_a_traceback(files):
    cmd = f"{sys.executable} -m antnav.cli info {files['flipped']} --json | head -1"
    res = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr, res.stderr
    assert len(res.stdout.splitlines()) == 1
    assert res.returncode in (1, 141)  # the damage verdict, or the closed pipe's 141
