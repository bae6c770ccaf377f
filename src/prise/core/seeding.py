"""The one per-task seed recipe: demo generation, the train/val split and rollouts all derive a
task's randomness from (seed, task name), so it never depends on task order or worker scheduling."""

from __future__ import annotations

import zlib

import numpy as np


def task_seed(seed: int, task: str) -> int:
    """A 31-bit seed of ``task`` under the run-level ``seed``."""
    return (seed * 1_000_003 + zlib.crc32(task.encode())) % (2**31)


def task_rng(seed: int, task: str, *stream: int) -> np.random.Generator:
    """A generator of ``task`` under ``seed``; ``stream`` (e.g. an episode index) picks one of its
    independent sub-streams."""
    return np.random.default_rng([task_seed(seed, task), *stream])


def episode_reset(seed: int, task: str, episode: int, variations: int = 50) -> dict[str, int]:
    """Reset arguments of evaluation episode ``episode`` of ``task``: a goal variation (MetaWorld
    has 50 per task) and an environment seed, the same whichever environment plays it."""
    rng = task_rng(seed, task, episode)
    return {"variation": int(rng.integers(variations)), "seed": int(rng.integers(2**31))}
