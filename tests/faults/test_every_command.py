"""Every command of `antnav --help` given a missing file, a truncated MCAP and a closed pipe
(`| head -1`): one line on stderr, no traceback, and the exit code the command documents.

The table below names, for each command, how it is handed a file it cannot open; a command that
reads no file a user names (it only writes one) says so and is given a bad argument instead. A new
command without a row fails the first test, so the table keeps up with `antnav --help`.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from antnav import cli

from .cliutil import assert_one_line_error

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "recordings" / "default-realtime.mcap"

# command -> argv with {missing} (a file that is not there) and {out} (a folder to write into);
# None: the command reads no file a user names, and `BAD_ARGUMENT` is used.
MISSING_FILE: dict[str, list[str] | None] = {
    "sim": ["sim", "--scenario", "{missing}.yaml", "--no-plot"],
    "launch": ["launch", "{missing}.yaml", "--dry-run"],
    "status": ["status", "--config", "{missing}.json5"],
    "goal": ["goal", "1", "2", "--config", "{missing}.json5"],
    "drive": ["drive", "0", "0", "--config", "{missing}.json5"],
    "certs": None,  # writes a CA and certificates, reads nothing
    "run": ["run", "perception", "--config", "{missing}.json5"],
    "record": ["record", "--profile", "{missing}.yaml"],
    "info": ["info", "{missing}.mcap"],
    "recover": ["recover", "{missing}.mcap", "{out}/recovered.mcap"],
    "replay": ["replay", "{missing}.mcap", "--stage", "perception"],
    "clip": ["clip", "{missing}.mcap", "{out}/clip.mcap"],
    "plot": ["plot", "{missing}.mcap", "-o", "{out}/plot.png"],
    "import": ["import", "carmen", "{missing}.log", "-o", "{out}/log.mcap"],
    "paper": None,  # writes tables and figures, reads nothing
    "foxglove": ["foxglove", "--config", "{missing}.json5"],
    "export": ["export", "foxglove", "{missing}.mcap", "{out}/viewer.mcap"],
    "bench": ["bench", "report", "{missing}"],
}
BAD_ARGUMENT = {"certs": ["certs", "init"], "paper": ["paper", "--runs", "many"]}

# The commands that read an MCAP file, and their verdict on one cut short as a killed writer leaves
# it: everything up to the cut is read, the cut is noted (at most one line), exit code 0.
TRUNCATED_MCAP = {
    "info": ["info", "{cut}"],
    "recover": ["recover", "{cut}", "{out}/recovered.mcap"],
    "replay": ["replay", "{cut}", "--stage", "perception"],
    "clip": ["clip", "{cut}", "{out}/clip.mcap"],
    "plot": ["plot", "{cut}", "-o", "{out}/plot.png"],
    "export": ["export", "foxglove", "{cut}", "{out}/viewer.mcap"],
}


def fill(argv: list[str], **paths) -> list[str]:
    return [a.format(**paths) for a in argv]


def run_all(argvs: dict[str, list[str]], shell: str = "{cmd}", timeout: float = 300.0) -> dict[str, tuple[int, str]]:
    """Each argv as its own `antnav` program, all started at once (bounded by their count):
    name -> (exit code, stderr)."""
    procs = {}
    for name, argv in argvs.items():
        cmd = " ".join([sys.executable, "-m", "antnav.cli", *argv])
        procs[name] = subprocess.Popen(["bash", "-o", "pipefail", "-c", shell.format(cmd=cmd)],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       stdin=subprocess.DEVNULL)
    results = {}
    for name, proc in procs.items():
        _out, err = proc.communicate(timeout=timeout)
        results[name] = (proc.returncode, err)
    return results


def test_the_table_names_every_command():
    assert set(MISSING_FILE) == set(cli.COMMANDS)
    assert {k for k, v in MISSING_FILE.items() if v is None} == set(BAD_ARGUMENT)


def test_a_missing_file_is_one_line_naming_it_and_exit_code_2(tmp_path):
    missing = str(tmp_path / "not-there")
    argvs = {name: fill(argv, missing=missing, out=str(tmp_path)) for name, argv in MISSING_FILE.items() if argv}
    for name, (code, err) in run_all(argvs).items():
        assert_one_line_error(err, code, 2)
        assert "not-there" in err, (name, err)
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())  # nothing written for a failed run


def test_a_bad_argument_is_one_line_and_exit_code_2():
    for name, (code, err) in run_all(BAD_ARGUMENT).items():
        assert_one_line_error(err, code, 2)
        assert f"antnav {name}" in err, (name, err)


def test_a_truncated_recording_is_read_up_to_the_cut(files, tmp_path):
    argvs = {name: fill(argv, cut=files["truncated"], out=str(tmp_path)) for name, argv in TRUNCATED_MCAP.items()}
    for name, (code, err) in run_all(argvs).items():
        assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, (name, err)
        if name != "replay":  # stage replay's verdict is on the outputs it can check
            assert code == 0, (name, code, err)
    for written in ("recovered.mcap", "clip.mcap", "plot.png", "viewer.mcap"):
        assert (tmp_path / written).stat().st_size > 1000, written


@pytest.mark.parametrize("what", ["help", "output"])
def test_a_closed_pipe_is_no_traceback(what, tmp_path):
    """`antnav X ... | head -1`: the reader goes away after one line; the command ends without a
    traceback or an 'Exception ignored' at exit, with its own exit code or 141 (SIGPIPE's)."""
    if what == "help":
        argvs = {name: [name, "--help"] for name in cli.COMMANDS}
        argvs["bench"] = ["bench", "run", "--help"]
    else:  # commands whose normal answer is many lines
        argvs = {"info": ["info", str(CLIP), "--json"], "info --check": ["info", str(CLIP), "--check"],
                 "usage": ["--help"], "bench": ["bench"],
                 "clip": ["clip", str(CLIP), str(tmp_path / "c.mcap"), "--topics", "scan"]}
    for name, (code, err) in run_all(argvs, shell="{cmd} | head -1 >/dev/null").items():
        assert "Traceback" not in err and "Exception ignored" not in err, (name, err)
        assert code in (0, 141) or (name == "bench" and code == 2), (name, code, err)  # bare `bench`: usage, 2
