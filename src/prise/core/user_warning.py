"""A warning a user should read: one ``prise: warning: ...`` line on stderr, from the first
process only (not once per DDP rank), once per message. Python's `warnings` would prefix a source
line and be hidden by filters; these say what is wrong and what to try."""

from __future__ import annotations

import os
import sys

_said: set[str] = set()


def warn_user(message: str) -> None:
    """Print ``prise: warning: <message>`` once in this process (rank 0 only under DDP)."""
    rank = os.environ.get("RANK") or os.environ.get("LOCAL_RANK") or "0"
    if message in _said or rank != "0":
        return
    _said.add(message)
    print(f"prise: warning: {message}", file=sys.stderr, flush=True)
