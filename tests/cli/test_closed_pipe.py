"""A console tool whose reader went away (`prise-study --status | head`) stops without a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from prise.cli.closed_pipe import CLOSED_PIPE_STATUS

ROOT = Path(__file__).parents[2]


def _run_into_closed_pipe(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the tool writes its first line
    try:
        return subprocess.run(
            [sys.executable, "-c", f"import sys; {code}"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            cwd=cwd,
            timeout=120,
        )
    finally:
        os.close(write_end)


def test_status_stops_quietly_when_its_reader_closed_the_pipe(tmp_path: Path) -> None:
    args = ["cpu", "--seeds", "0", "--root", str(tmp_path), "--status"]
    status = f"from prise.cli.study import main; sys.exit(main({args!r}))"
    done = _run_into_closed_pipe(status, ROOT)
    assert "Traceback" not in done.stderr, done.stderr
    assert "BrokenPipeError" not in done.stderr
    assert done.returncode == CLOSED_PIPE_STATUS


def test_without_the_wrapper_python_would_print_a_traceback(tmp_path: Path) -> None:
    """The case the wrapper exists for: the same print, unwrapped, ends in BrokenPipeError."""
    done = _run_into_closed_pipe("print('x' * 100000); sys.stdout.flush()", tmp_path)
    assert "BrokenPipeError" in done.stderr
