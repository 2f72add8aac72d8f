"""Running antnav commands as a user does, and checking what a command-line error must look like."""
from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import uuid

from antnav import cli


def run_cli(*argv: str, timeout: float = 180.0, cwd=None, marker: str | None = None) -> subprocess.CompletedProcess:
    """`antnav ARGV` as a new program; `marker` is put in its environment so that any process it
    leaves behind can be found (left_behind)."""
    env = dict(os.environ)
    if marker:
        env["ANTNAV_TEST_MARKER"] = marker
    return subprocess.run([sys.executable, "-m", "antnav.cli", *argv], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env, stdin=subprocess.DEVNULL)


def call_cli(*argv: str) -> tuple[int, str, str]:
    """`antnav ARGV` in this process (for commands that start nothing): (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(list(argv))
        except SystemExit as exc:  # argparse's own exit, as the program would end
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()


def new_marker() -> str:
    return f"faults-{uuid.uuid4().hex[:12]}"


def left_behind(marker: str) -> list[int]:
    """Processes still running whose environment carries `marker`."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as fh:
                if f"ANTNAV_TEST_MARKER={marker}".encode() in fh.read():
                    with open(f"/proc/{entry}/stat") as st:
                        if st.read().rsplit(")", 1)[-1].split()[0] != "Z":
                            pids.append(int(entry))
        except OSError:
            continue
    return pids


def assert_one_line_error(stderr: str, code: int, expect_code: int | None = 2, contains: str | None = None) -> None:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr, stderr
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {stderr!r}"
    if expect_code is None:
        assert code != 0, (code, stderr)
    else:
        assert code == expect_code, (code, stderr)
    if contains is not None:
        assert contains in lines[0], (contains, lines[0])
