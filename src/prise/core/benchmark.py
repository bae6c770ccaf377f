"""Which benchmark a demo file was recorded in, from its ``env_args`` (kept in every demo file and
checkpoint): the name envs/ builds its environments by and run names carry as their suite."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def benchmark_of(env_args: Mapping[str, Any]) -> str:
    """``env_args["type"]`` where a generator wrote a benchmark's name (``"metaworld"``); LIBERO's
    own files carry robosuite's env type there (a number): they are ``"libero"``."""
    kind = env_args.get("type")
    return kind if isinstance(kind, str) else "libero"
