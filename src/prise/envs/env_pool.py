"""A pool of environments spread over worker processes, stepped in batches.

Environment ``i`` lives in worker ``i % workers``; one message per worker carries the actions of
all its environments, so a step costs one round trip per worker, not per environment. Requests
can be left in flight (:meth:`EnvPool.step_async`, :meth:`EnvPool.step_wait`) so that the policy
computes one group's actions while the workers step another's. Results come back stacked
(`StepBatch`). A step may carry the next episode's reset arguments: a worker resets an
environment as soon as its episode ends (success or the last allowed step) and returns the new
first observation, saving a round trip per episode.
Workers are spawned (not forked) so that no GL or MuJoCo state is inherited; ``workers=0`` keeps
every environment in this process (simplest to debug).
"""

from __future__ import annotations

import multiprocessing as mp
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

EnvFactory = Callable[[], Any]


@dataclass
class StepRequest:
    """What to do with one environment in a step.

    Args:
        action: the action to apply.
        last: this is the episode's last allowed step (it ends even without success).
        reset: reset arguments of the next episode, applied as soon as this one ends.
        render: also return a frame rendered after the step (for videos).
    """

    action: np.ndarray
    last: bool = False
    reset: dict[str, Any] | None = None
    render: bool = False


@dataclass
class StepBatch:
    """The outcome of a step of ``k`` environments, stacked (cheap to send between processes).

    Args:
        obs: ``obs[key]: (k, ...)``; an environment's row is its next episode's first observation
            when it ``ended`` and a reset was requested.
        reward: ``(k,)`` rewards.
        success: ``(k,)`` whether the step succeeded.
        ended: ``(k,)`` whether the episode ended (success or its last allowed step).
        frames: position in the batch -> frame rendered after the step, for requests with ``render``.
    """

    obs: dict[str, np.ndarray]
    reward: np.ndarray
    success: np.ndarray
    ended: np.ndarray
    frames: dict[int, np.ndarray] = field(default_factory=dict)

    @staticmethod
    def merge(parts: Sequence[tuple[list[int], StepBatch]], k: int) -> StepBatch:
        """One batch of ``k`` rows from parts ``(positions, batch)``."""
        first = parts[0][1]
        out = StepBatch(
            {key: np.empty((k, *v.shape[1:]), v.dtype) for key, v in first.obs.items()},
            np.empty(k, np.float32), np.empty(k, bool), np.empty(k, bool),
        )  # fmt: skip
        for pos, part in parts:
            for key, v in part.obs.items():
                out.obs[key][pos] = v
            out.reward[pos], out.success[pos], out.ended[pos] = part.reward, part.success, part.ended
            out.frames.update({pos[j]: f for j, f in part.frames.items()})
        return out


def _stack(obs: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.stack([o[key] for o in obs]) for key in obs[0]}


def _step_envs(envs: Sequence[Any], requests: Sequence[StepRequest]) -> StepBatch:
    obs, reward, success, ended, frames = [], [], [], [], {}
    for j, (env, req) in enumerate(zip(envs, requests, strict=True)):
        o, r, ok, _ = env.step(req.action)
        if req.render:
            frames[j] = env.render()
        if (ok or req.last) and req.reset is not None:
            o = env.reset(**req.reset)
        obs.append(o)
        reward.append(r)
        success.append(ok)
        ended.append(ok or req.last)
    return StepBatch(
        _stack(obs), np.asarray(reward, np.float32), np.asarray(success), np.asarray(ended), frames
    )


def _reset_one(
    env: Any, kwargs: dict[str, Any], render: bool
) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    obs = env.reset(**kwargs)
    return obs, env.render() if render else None


def _remake(envs: Sequence[Any], factories: Sequence[EnvFactory]) -> list[Any]:
    for env in envs:
        env.close()
    return [f() for f in factories]


def _worker(conn: Connection) -> None:
    envs: list[Any] = []
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "make":
                envs = _remake(envs, arg)
                conn.send([env.max_path_length for env in envs])
            elif cmd == "reset":
                conn.send([_reset_one(envs[i], kw, r) for i, kw, r in arg])
            elif cmd == "step":
                ids, requests = arg
                conn.send(_step_envs([envs[i] for i in ids], requests))
            elif cmd == "close":
                for env in envs:
                    env.close()
                conn.send(None)
                return
    except (EOFError, KeyboardInterrupt):
        return


class EnvPool:
    """``size`` environments, in ``workers`` spawned processes (0: all in this process).

    Args:
        size: number of environments.
        workers: worker processes (at most ``size``); 0 keeps the environments in this process.
    """

    def __init__(self, size: int, workers: int = 0) -> None:
        if size < 1 or workers < 0:
            raise ValueError(f"EnvPool needs size >= 1 and workers >= 0, got size={size}, workers={workers}")
        self.size, self.workers = size, min(workers, size)
        self.envs: list[Any] = []
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        # per request in flight: (env ids, workers asked, the result when computed in-process)
        self.pending: deque[tuple[list[int], list[int], StepBatch | None]] = deque()
        ctx = mp.get_context("spawn")
        for _ in range(self.workers):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child,), daemon=True)
            proc.start()
            self.conns.append(parent)
            self.procs.append(proc)

    @property
    def in_process(self) -> bool:
        return self.workers == 0

    def _by_worker(self, idx: Sequence[int]) -> dict[int, list[tuple[int, int]]]:
        """Worker -> [(position in ``idx``, env index inside that worker)]."""
        out: dict[int, list[tuple[int, int]]] = {}
        for pos, i in enumerate(idx):
            out.setdefault(i % self.workers, []).append((pos, i // self.workers))
        return out

    def make(self, factories: Sequence[EnvFactory]) -> int:
        """(Re)create every environment; returns the episode step limit."""
        if len(factories) != self.size:
            raise ValueError(f"EnvPool.make needs {self.size} factories, got {len(factories)}")
        if self.in_process:
            self.envs = _remake(self.envs, factories)
            return int(min(env.max_path_length for env in self.envs))
        for w, conn in enumerate(self.conns):
            conn.send(("make", list(factories[w :: self.workers])))
        return int(min(min(conn.recv()) for conn in self.conns))

    def reset(
        self,
        kwargs: Sequence[dict[str, Any]],
        idx: Sequence[int] | None = None,
        render: Sequence[bool] | None = None,
    ) -> list[tuple[dict[str, np.ndarray], np.ndarray | None]]:
        """Reset environments ``idx`` (default: all); returns (observation, frame or None) each."""
        idx = list(range(len(kwargs))) if idx is None else list(idx)
        render = [False] * len(idx) if render is None else list(render)
        if self.pending:
            raise RuntimeError("EnvPool.reset while steps are in flight; call step_wait first")
        if self.in_process:
            return [_reset_one(self.envs[i], kw, r) for i, kw, r in zip(idx, kwargs, render, strict=True)]
        groups = self._by_worker(idx)
        for w, items in groups.items():
            self.conns[w].send(("reset", [(j, kwargs[pos], render[pos]) for pos, j in items]))
        out: list[Any] = [None] * len(idx)
        for w, items in groups.items():
            for (pos, _), res in zip(items, self.conns[w].recv(), strict=True):
                out[pos] = res
        return out

    def step_async(self, requests: Sequence[StepRequest], idx: Sequence[int]) -> None:
        """Send a step to environments ``idx`` without waiting; `step_wait` returns the results
        (requests are answered in the order they were sent)."""
        idx = list(idx)
        if self.in_process:
            self.pending.append((idx, [], _step_envs([self.envs[i] for i in idx], requests)))
            return
        groups = self._by_worker(idx)
        for w, items in groups.items():
            self.conns[w].send(("step", ([j for _, j in items], [requests[pos] for pos, _ in items])))
        self.pending.append((idx, list(groups), None))

    def step_wait(self) -> StepBatch:
        """Results of the oldest request still in flight, rows in the order of its ``idx``."""
        idx, workers, done = self.pending.popleft()
        if done is not None:
            return done
        groups = self._by_worker(idx)
        parts = [([pos for pos, _ in groups[w]], self.conns[w].recv()) for w in workers]
        return StepBatch.merge(parts, len(idx))

    def close(self) -> None:
        """Close every environment and stop the workers."""
        if self.in_process:
            for env in self.envs:
                env.close()
            self.envs = []
            return
        while self.pending:
            try:
                self.step_wait()
            except (BrokenPipeError, EOFError):
                break
        for conn in self.conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError):
                pass
        for proc in self.procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
