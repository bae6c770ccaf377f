"""Play many episodes with one batched agent over an `EnvPool`, keeping the workers busy.

Episodes are dealt to the pool's environments in turn (environment ``s`` plays episodes
``s, s + size, ...``), so an episode's outcome never depends on timing. The environments are
split into groups that take turns: while the workers step one group, the agent computes the
next actions of another (``groups=2`` overlaps policy and simulation; ``groups=1`` is lockstep).
An environment whose episode ends is reset inside its worker in the same round trip. When a
worker dies, `EpisodesInterrupted` carries the episodes that finished; `play_all` restarts the
worker and re-plays the others.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from prise.core.phase_clock import RUN_CLOCK
from prise.envs.env_pool import EnvPool, StepRequest, WorkerDied

MAX_RESTARTS = 3  # worker deaths tolerated per `play_all` before the evaluation fails


class BatchAgent(Protocol):
    """What the runner needs of an agent (`SkillAgent`, `ActionAgent`)."""

    def reset(self, n: int) -> None: ...
    def restart(self, idx: Sequence[int]) -> None: ...
    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray: ...


@dataclass
class Episode:
    """One episode to play.

    Args:
        reset: keyword arguments of the environment's ``reset`` (goal variation, seed).
        record: keep its frames (only for an environment's first episode).
    """

    reset: dict[str, Any]
    record: bool = False


@dataclass
class EpisodeResult:
    """How an episode went; ``frames`` only when it was recorded."""

    success: bool
    length: int
    frames: list[np.ndarray] = field(default_factory=list)


class EpisodesInterrupted(RuntimeError):
    """A worker died during `run_episodes`: ``results[i]`` is episode i's result, or None when it
    did not finish; ``steps`` the environment steps taken."""

    def __init__(self, cause: WorkerDied, results: list[EpisodeResult | None], steps: int) -> None:
        super().__init__(str(cause))
        self.cause, self.results, self.steps = cause, results, steps


def play_all(
    pool: EnvPool,
    agent: BatchAgent,
    episodes: Sequence[Episode],
    limit: int,
    groups: int = 2,
    log: Callable[[str], None] = print,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> tuple[list[EpisodeResult], int]:
    """`run_episodes`, surviving worker deaths: the dead worker is spawned again with its
    environments and the episodes that did not finish are played again (an episode's outcome
    depends only on its reset arguments and the policy, so a re-play is the same episode).
    ``on_episode`` is called with each result as its episode ends (a progress bar)."""
    results: list[EpisodeResult | None] = [None] * len(episodes)
    total = 0
    for attempt in range(MAX_RESTARTS + 1):
        todo = [i for i, r in enumerate(results) if r is None]
        try:
            done, steps = run_episodes(pool, agent, [episodes[i] for i in todo], limit, groups, on_episode)
        except EpisodesInterrupted as err:
            if attempt == MAX_RESTARTS or pool.in_process:
                raise err.cause from err
            for i, r in zip(todo, err.results, strict=True):
                results[i] = r
            total += err.steps
            restarted = pool.restart_dead()
            left = sum(r is None for r in results)
            log(f"{err}: restarted worker(s) {restarted}; re-playing its {left} unfinished episode(s)")
            continue
        for i, r in zip(todo, done, strict=True):
            results[i] = r
        return [r for r in results if r is not None], total + steps
    raise AssertionError("unreachable")


def run_episodes(
    pool: EnvPool,
    agent: BatchAgent,
    episodes: Sequence[Episode],
    limit: int,
    groups: int = 2,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> tuple[list[EpisodeResult], int]:
    """Play ``episodes`` (each at most ``limit`` steps); returns their results, in order, and the
    number of environment steps taken. The environments must yield the agent's observation keys."""
    n = min(pool.size, len(episodes))
    for e, ep in enumerate(episodes):
        if ep.record and e >= n:
            raise ValueError(f"episode {e} cannot be recorded: only the first {n} episodes can")
    plan = [list(range(s, len(episodes), pool.size)) for s in range(n)]  # episodes of each env
    at = [0] * n  # position of each env in its plan
    steps, total = np.zeros(n, dtype=int), 0
    results: list[EpisodeResult | None] = [None] * len(episodes)
    frames: dict[int, list[np.ndarray]] = {}

    try:
        with RUN_CLOCK.measure("eval/simulation"):
            first = pool.reset(
                [episodes[p[0]].reset for p in plan], range(n), [episodes[p[0]].record for p in plan]
            )
    except WorkerDied as err:
        raise EpisodesInterrupted(err, results, 0) from err
    obs = {k: np.stack([o[k] for o, _ in first]) for k in first[0][0]}  # obs[key]: (n, ...)
    for s, (_, frame) in enumerate(first):
        if frame is not None:
            frames[s] = [frame]
    agent.reset(n)

    def submit(idx: list[int]) -> None:
        with RUN_CLOCK.measure("eval/policy"):
            actions = agent.act({k: v[idx] for k, v in obs.items()}, idx)
        requests = []
        for j, s in enumerate(idx):
            nxt = plan[s][at[s] + 1] if at[s] + 1 < len(plan[s]) else None
            requests.append(
                StepRequest(
                    actions[j],
                    last=steps[s] + 1 >= limit,
                    reset=None if nxt is None else episodes[nxt].reset,
                    render=s in frames,
                )
            )
        with RUN_CLOCK.measure("eval/simulation"):  # in-process pools step here
            pool.step_async(requests, idx)

    size = -(-n // max(1, min(groups, n)))
    in_flight = [list(range(g, min(g + size, n))) for g in range(0, n, size)]
    threads = torch.get_num_threads()
    if pool.workers:  # idle OpenMP threads spin and take the workers' cores (2.3x slower seen)
        torch.set_num_threads(1)
    try:
        for idx in in_flight:
            submit(idx)
        while in_flight:
            idx = in_flight.pop(0)
            with RUN_CLOCK.measure("eval/simulation"):
                batch = pool.step_wait()
            for k, v in batch.obs.items():
                obs[k][idx] = v
            steps[idx] += 1
            total += len(idx)
            for j, frame in batch.frames.items():
                frames[idx[j]].append(frame)
            restarted, still = [], []
            for j, s in enumerate(idx):
                if not batch.ended[j]:
                    still.append(s)
                    continue
                result = EpisodeResult(bool(batch.success[j]), int(steps[s]), frames.pop(s, []))
                results[plan[s][at[s]]] = result
                if on_episode is not None:
                    on_episode(result)
                at[s], steps[s] = at[s] + 1, 0
                if at[s] < len(plan[s]):  # the worker already reset it for its next episode
                    restarted.append(s)
                    still.append(s)
            if restarted:
                agent.restart(restarted)
            if still:
                submit(still)
                in_flight.append(still)
    except WorkerDied as err:
        raise EpisodesInterrupted(err, results, total) from err
    finally:
        torch.set_num_threads(threads)
        RUN_CLOCK.count("env_steps", total)
    return [r for r in results if r is not None], total
