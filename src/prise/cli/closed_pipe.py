"""Console tools that stop quietly when their reader goes away (`prise-study --status | head`).

Python raises ``BrokenPipeError`` on the write after the reader closed the pipe, and again when
it flushes stdout at exit, so a tool piped into ``head`` ends in two tracebacks. A reader that
closed the pipe wanted no more output: the tool stops with the shell's status for SIGPIPE
(128 + 13) and prints nothing more.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable
from typing import ParamSpec

P = ParamSpec("P")

CLOSED_PIPE_STATUS = 141  # 128 + SIGPIPE, what `yes | head` reports for `yes`


def stops_quietly_on_closed_pipe(main: Callable[P, int]) -> Callable[P, int]:
    """Wrap a console tool's ``main`` so a closed stdout ends it with status 141, no traceback."""

    @functools.wraps(main)
    def wrapped(*args: P.args, **kwargs: P.kwargs) -> int:
        try:
            try:
                return main(*args, **kwargs)
            finally:  # also after argparse's SystemExit (--help); buffered output fails here
                sys.stdout.flush()
        except BrokenPipeError:
            # Python's own flush at exit would raise again: point stdout at /dev/null first.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
            return CLOSED_PIPE_STATUS

    return wrapped
