"""A pool of environments spread over worker processes, stepped in batches.

Environment ``i`` lives in worker ``i % workers``; one message per worker carries the actions of
all its environments, so a step costs one round trip per worker, not per environment. Requests
can be left in flight (:meth:`EnvPool.step_async`, :meth:`EnvPool.step_wait`) so that the policy
computes one group's actions while the workers step another's. Results come back stacked
(`StepBatch`). A step may carry the next episode's reset arguments: a worker resets an
environment as soon as its episode ends (success or the last allowed step) and returns the new
first observation, saving a round trip per episode.
Workers are spawned (not forked) so that no GL or MuJoCo state is inherited; ``workers=0`` keeps
every environment in this process (simplest to debug). A worker that dies (a MuJoCo or EGL crash)
raises `WorkerDied` from the call that finds it dead; `EnvPool.restart_dead` spawns it again with
its environments, and the episode runner's caller re-plays the episodes it lost.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

EnvFactory = Callable[[], Any]
CLOSE_TIMEOUT_S = 5.0  # a worker that has not closed its environments by then is killed


class WorkerDied(RuntimeError):
    """A worker process ended while the pool was using it.

    Args:
        worker: its index in the pool.
        exitcode: its exit code (negative: killed by that signal), if known.
    """

    def __init__(self, worker: int, exitcode: int | None) -> None:
        super().__init__(f"env worker {worker} died (exit code {exitcode})")
        self.worker, self.exitcode = worker, exitcode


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
            np.empty(k, np.float32),
            np.empty(k, bool),
            np.empty(k, bool),
        )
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
        self.factories: list[EnvFactory] = []
        self.dead: set[int] = set()
        for _ in range(self.workers):
            conn, proc = self._spawn()
            self.conns.append(conn)
            self.procs.append(proc)

    @staticmethod
    def _spawn() -> tuple[Connection, Any]:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(child,), daemon=True)
        proc.start()
        child.close()  # the parent's copy: a dead worker then reads as EOF, not a hang
        return parent, proc

    def _send(self, w: int, msg: tuple[str, Any]) -> None:
        try:
            self.conns[w].send(msg)
        except (BrokenPipeError, ConnectionResetError, EOFError, OSError) as err:
            raise self._died(w) from err

    def _recv(self, w: int) -> Any:
        try:
            return self.conns[w].recv()
        except (EOFError, ConnectionResetError, OSError) as err:
            raise self._died(w) from err

    def _died(self, w: int) -> WorkerDied:
        self.dead.add(w)
        self.procs[w].join(timeout=1.0)
        return WorkerDied(w, self.procs[w].exitcode)

    def restart_dead(self) -> list[int]:
        """Spawn every dead worker again and rebuild its environments; returns their indices.
        Requests still in flight are dropped (their episodes are to be re-played)."""
        while self.pending:  # drain the live workers' answers so that the pipes stay in step
            _, workers, _ = self.pending.popleft()
            for w in workers:
                if w not in self.dead:
                    with contextlib.suppress(WorkerDied):
                        self._recv(w)
        restarted = sorted(self.dead)
        for w in restarted:
            if self.procs[w].is_alive():
                self.procs[w].kill()
            self.conns[w].close()
            self.conns[w], self.procs[w] = self._spawn()
            if self.factories:
                self._send(w, ("make", list(self.factories[w :: self.workers])))
                self._recv(w)
        self.dead.clear()
        return restarted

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
        self.factories = list(factories)
        if self.in_process:
            self.envs = _remake(self.envs, factories)
            return int(min(env.max_path_length for env in self.envs))
        for w in range(self.workers):
            self._send(w, ("make", list(factories[w :: self.workers])))
        return int(min(min(self._recv(w)) for w in range(self.workers)))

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
            self._send(w, ("reset", [(j, kwargs[pos], render[pos]) for pos, j in items]))
        out: list[Any] = [None] * len(idx)
        died: WorkerDied | None = None
        for w, items in groups.items():  # every live worker's answer is read, even after a death
            try:
                for (pos, _), res in zip(items, self._recv(w), strict=True):
                    out[pos] = res
            except WorkerDied as err:
                died = died or err
        if died is not None:
            raise died
        return out

    def step_async(self, requests: Sequence[StepRequest], idx: Sequence[int]) -> None:
        """Send a step to environments ``idx`` without waiting; `step_wait` returns the results
        (requests are answered in the order they were sent)."""
        idx = list(idx)
        if self.in_process:
            self.pending.append((idx, [], _step_envs([self.envs[i] for i in idx], requests)))
            return
        groups = self._by_worker(idx)
        sent = []
        try:
            for w, items in groups.items():
                self._send(w, ("step", ([j for _, j in items], [requests[pos] for pos, _ in items])))
                sent.append(w)
        finally:
            self.pending.append((idx, sent, None))

    def step_wait(self) -> StepBatch:
        """Results of the oldest request still in flight, rows in the order of its ``idx``."""
        idx, workers, done = self.pending.popleft()
        if done is not None:
            return done
        groups = self._by_worker(idx)
        parts, died = [], None
        for w in workers:  # every live worker's answer is read, even after a death
            try:
                parts.append(([pos for pos, _ in groups[w]], self._recv(w)))
            except WorkerDied as err:
                died = died or err
        if died is not None:
            raise died
        return StepBatch.merge(parts, len(idx))

    def close(self) -> None:
        """Close every environment and stop the workers."""
        if self.in_process:
            for env in self.envs:
                env.close()
            self.envs = []
            return
        while self.pending:
            with contextlib.suppress(WorkerDied):
                self.step_wait()
        for w, conn in enumerate(self.conns):  # ask all first: the workers close in parallel
            if w not in self.dead:
                with contextlib.suppress(BrokenPipeError, ConnectionResetError, OSError):
                    conn.send(("close", None))
        for w, (conn, proc) in enumerate(zip(self.conns, self.procs, strict=True)):
            if w not in self.dead and conn.poll(CLOSE_TIMEOUT_S):
                with contextlib.suppress(EOFError, ConnectionResetError, OSError):
                    conn.recv()
            proc.join(timeout=1.0)
            if proc.is_alive():  # stuck in a renderer's teardown: its process ends it anyway
                proc.kill()
                proc.join()
            conn.close()
