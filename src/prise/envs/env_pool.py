"""A pool of environments stepped in lockstep, in worker processes (or in this process).

The policy runs once per step for the whole batch in the main process; each worker owns one
environment. Workers are spawned (not forked) so that no GL or MuJoCo state is inherited.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

EnvFactory = Callable[[], Any]


def _worker(conn: Connection) -> None:
    env = None
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "make":
                if env is not None:
                    env.close()
                env = arg()
                conn.send(env.max_path_length)
            elif cmd == "reset":
                conn.send(env.reset(**arg))
            elif cmd == "step":
                obs, reward, success, _ = env.step(arg)
                conn.send((obs, reward, success))
            elif cmd == "render":
                conn.send(env.render())
            elif cmd == "close":
                if env is not None:
                    env.close()
                conn.send(None)
                return
    except (EOFError, KeyboardInterrupt):
        return


class EnvPool:
    """``size`` environments; ``workers=0`` keeps them in this process (simplest to debug).

    Args:
        size: number of environments.
        workers: 0 for in-process, else one spawned process per environment.
    """

    def __init__(self, size: int, workers: int = 0) -> None:
        self.size, self.in_process = size, workers == 0
        self.envs: list[Any] = []
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        if not self.in_process:
            ctx = mp.get_context("spawn")
            for _ in range(size):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child,), daemon=True)
                proc.start()
                self.conns.append(parent)
                self.procs.append(proc)

    def make(self, factories: Sequence[EnvFactory]) -> int:
        """(Re)create every environment; returns the episode step limit."""
        if self.in_process:
            for env in self.envs:
                env.close()
            self.envs = [f() for f in factories]
            return int(self.envs[0].max_path_length)
        for conn, f in zip(self.conns, factories, strict=True):
            conn.send(("make", f))
        return int([conn.recv() for conn in self.conns][0])

    def _call(self, cmd: str, args: Sequence[Any], idx: Sequence[int]) -> list[Any]:
        if self.in_process:
            out = []
            for i, a in zip(idx, args, strict=True):
                env = self.envs[i]
                if cmd == "reset":
                    out.append(env.reset(**a))
                elif cmd == "step":
                    obs, reward, success, _ = env.step(a)
                    out.append((obs, reward, success))
                else:
                    out.append(env.render())
            return out
        for i, a in zip(idx, args, strict=True):
            self.conns[i].send((cmd, a))
        return [self.conns[i].recv() for i in idx]

    def reset(self, kwargs: Sequence[dict[str, Any]]) -> list[dict[str, np.ndarray]]:
        return self._call("reset", kwargs, range(len(kwargs)))

    def step(
        self, actions: np.ndarray, idx: Sequence[int]
    ) -> list[tuple[dict[str, np.ndarray], float, bool]]:
        return self._call("step", [actions[j] for j in range(len(idx))], idx)

    def render(self, i: int) -> np.ndarray:
        return self._call("render", [None], [i])[0]

    def close(self) -> None:
        if self.in_process:
            for env in self.envs:
                env.close()
            self.envs = []
            return
        for conn in self.conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError):
                pass
        for proc in self.procs:
            proc.join(timeout=5)
