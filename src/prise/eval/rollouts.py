"""`evaluate`: roll a policy out on tasks for given episodes, with a seed, over an env pool.

Episode ``i`` of a task always plays the same goal variation and reset seed
(`prise.core.seeding.episode_reset`), whichever environment, worker or DDP rank plays it, so
evaluations of different checkpoints and methods see the same episodes.
"""

from __future__ import annotations

import functools
import inspect
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch.distributed as dist

from prise.core.eval_task import EvalTask
from prise.core.phase_clock import RUN_CLOCK
from prise.core.seeding import episode_reset, task_seed
from prise.envs.env_pool import EnvPool
from prise.envs.episode_runner import Episode, EpisodeResult, play_all
from prise.envs.factory import make_selected_env
from prise.eval.rollout_progress import RolloutProgress

log = logging.getLogger(__name__)
EpisodeRow = tuple[int, bool, int]  # (episode index, success, length)


class TaskEnvs:
    """An `EnvPool` holding one task's environments at a time, kept between evaluations (spawning
    workers and building environments costs seconds; a one-task run builds them once).

    Args:
        workers: worker processes (0: in this process; ``None``: ``cpu_count - 1``, at least 1,
            leaving a core for the policy).
        renderable: how many of every pool's environments can record a video (``True``: one), so
            that a run whose evaluations record now and then builds its pool once (a renderable
            environment steps as fast).
    """

    def __init__(self, workers: int | None = None, renderable: int = 0) -> None:
        self.workers = max(1, (os.cpu_count() or 2) - 1) if workers is None else workers
        self.renderable = int(renderable)
        self.pool: EnvPool | None = None
        self.key: tuple[str, int, int | None] | None = None  # (task, renderable envs, max_steps) held
        self.limit = 0

    def get(
        self, task: EvalTask, size: int, seed: int, record: int, max_steps: int | None = None
    ) -> tuple[EnvPool, int]:
        """``size`` environments of ``task``, the first ``record`` of them able to render, and
        their episode step limit (``max_steps``, or the environment's default)."""
        with RUN_CLOCK.measure("eval/env construction"):
            return self._get(task, size, seed, int(record), max_steps)

    def _get(
        self, task: EvalTask, size: int, seed: int, record: int, max_steps: int | None
    ) -> tuple[EnvPool, int]:
        if self.pool is None or self.pool.size != size:
            self.close()
            self.pool = EnvPool(size, self.workers)
        renderable = min(size, max(record, self.renderable))
        # a renderable pool plays unrecorded episodes as well: a run's evaluations with and
        # without a video share one pool (a CPU-protocol run, videos at evaluations 5 and 10, built 4)
        held_task, held_renderable, held_steps = self.key or (None, 0, None)
        if (held_task, held_steps) != (task.name, max_steps) or held_renderable < renderable:
            env_seed = task_seed(seed, task.name)
            factories = [
                functools.partial(
                    make_selected_env,
                    task.name,
                    task.env_args,
                    env_seed,
                    j < renderable,
                    task.obs_keys,
                    max_steps,
                )
                for j in range(size)
            ]
            self.limit, self.key = self.pool.make(factories), (task.name, renderable, max_steps)
        return self.pool, self.limit

    def close(self) -> None:
        """Stop the workers and close the environments."""
        if self.pool is not None:
            self.pool.close()
        self.pool, self.key = None, None


@dataclass
class Rollouts:
    """What `evaluate` played: per task, ``(episode, success, length)`` rows in episode order, the
    recorded episodes (frames, success, length) when asked for, and, for an agent that plans
    chunks (`ChunkTokenAgent`), the chunks it planned and how many decoded from malformed sequences."""

    episodes: dict[str, list[EpisodeRow]] = field(default_factory=dict)
    videos: dict[str, list[EpisodeResult]] = field(default_factory=dict)
    plans: dict[str, tuple[int, int]] = field(default_factory=dict)


def evaluate(
    policy: Any,
    tasks: Sequence[EvalTask],
    episodes: Sequence[int],
    seed: int,
    envs: TaskEnvs,
    num_envs: int = 10,
    max_steps: int | None = None,
    agent_options: Mapping[str, Any] | None = None,
    video_episodes: int = 0,
    progress: RolloutProgress | None = None,
) -> Rollouts:
    """Play ``episodes`` (indices) of every task with ``policy.make_agent`` (a PRISE module).

    Args:
        policy: a module with ``make_agent(task_emb, **agent_options)``, in eval mode.
        tasks: the tasks (names, env_args, observation keys, embeddings).
        episodes: which episode indices to play (e.g. this DDP rank's share).
        seed: the evaluation seed (goal variations and environment seeds).
        envs: the environments, kept between calls.
        num_envs: environments stepped together (the policy's batch).
        max_steps: episode step limit (default: the environment's own).
        agent_options: options of the policy's agent (a skill policy's ``max_open_loop``); one
            its ``make_agent`` does not take is an error naming it.
        video_episodes: record each task's first this many episodes (at most ``num_envs``: each
            environment records its first episode), when ``episodes`` starts at episode 0.
        progress: told of each episode as it ends (a live bar).
    """
    out = Rollouts()
    options = dict(agent_options or {})
    try:
        inspect.signature(policy.make_agent).bind(None, **options)
    except TypeError as err:
        raise ValueError(
            f"{type(policy).__name__}'s rollout agent takes no {sorted(options)} ({err})"
        ) from err
    if not episodes:
        return out
    for task in tasks:
        size = max(1, min(num_envs, len(episodes)))
        recorded = min(video_episodes, size) if episodes[0] == 0 else 0
        pool, limit = envs.get(task, size, seed, recorded, max_steps)
        agent = policy.make_agent(task.embedding(), **options)
        plays = [
            Episode(episode_reset(seed, task.name, ep), record=j < recorded) for j, ep in enumerate(episodes)
        ]
        results, _ = play_all(
            pool,
            agent,
            plays,
            min(limit, max_steps or limit),
            log=lambda m, t=task.name: log.warning(f"{t}: {m}"),
            on_episode=progress,
        )
        out.episodes[task.name] = [(ep, r.success, r.length) for ep, r in zip(episodes, results, strict=True)]
        if recorded:
            out.videos[task.name] = list(results[:recorded])
        if hasattr(agent, "malformed"):  # a chunk planner counts what it could not decode whole
            out.plans[task.name] = (int(agent.plans), int(agent.malformed))
    return out


def _from_every_rank(local: Any, world: int) -> list[Any]:
    """Every rank's ``local``, in rank order (only this one outside DDP)."""
    if world == 1 or not (dist.is_available() and dist.is_initialized()):
        return [local]
    parts: list[Any] = [None] * world
    dist.all_gather_object(parts, local)
    return parts


def gather_plans(local: dict[str, tuple[int, int]], world: int) -> dict[str, tuple[int, int]]:
    """Every rank's ``(plans, malformed)`` counts, summed per task (every rank gets the sums)."""
    summed: dict[str, tuple[int, int]] = {}
    for part in _from_every_rank(local, world):
        for task, (plans, malformed) in part.items():
            before = summed.get(task, (0, 0))
            summed[task] = (before[0] + plans, before[1] + malformed)
    return summed


def gather_episodes(local: dict[str, list[EpisodeRow]], world: int) -> dict[str, list[EpisodeRow]]:
    """Every rank's rows, merged and sorted by episode (every rank gets all of them)."""
    merged: dict[str, list[EpisodeRow]] = {}
    for part in _from_every_rank(local, world):
        for task, rows in part.items():
            merged.setdefault(task, []).extend(rows)
    return {t: sorted(rows) for t, rows in merged.items()}
