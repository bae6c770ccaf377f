"""`RunLock`: one study process per run folder, so that several `prise-study` processes can share
one study's runs (on 2 cores: two processes, each running one run at a time).

A lock is a file ``<experiment folder>/.<run name>.lock`` created exclusively; it names the study
process and, once started, its ``prise fit`` child. A lock whose processes are all gone (a killed
study) is stale and taken over; one with a live process makes the run busy (`RunBusy`).
`share_work` runs a study's list of steps in such a process, taking whichever is free; with
``leave_held`` it leaves the last runs to the processes holding them, whose last writes the table.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import TypeVar

from prise.core.atomic_write import _alive

T = TypeVar("T")


class RunBusy(RuntimeError):
    """The run is being trained by another live study process (its lock names it)."""


def lock_path(base: Path, run_name: str) -> Path:
    return base / f".{run_name}.lock"


def holders(path: Path) -> list[int]:
    """The process ids a lock file names (none when it is not there)."""
    try:
        return [int(p) for p in path.read_text().split() if p.isdigit()]
    except OSError:
        return []


def live_holders(path: Path) -> list[int]:
    """The processes a lock file names that are still running (none: free or stale)."""
    return [p for p in holders(path) if _alive(p)]


def study_processes(root: Path) -> int:
    """How many study processes work on the study under ``root`` now: this one and each other
    one that holds a run's lock there."""
    others = {pids[0] for path in root.rglob(".*.lock") if (pids := holders(path)) and _alive(pids[0])}
    return len(others - {os.getpid()}) + 1


class RunLock:
    """Hold ``lock_path(base, run_name)`` while a run trains (a context manager).

    Args:
        base: the experiment folder the run's folder is in.
        run_name: the run's name (its folder's name).
    """

    def __init__(self, base: Path, run_name: str) -> None:
        self.path = lock_path(base, run_name)
        self.pids = [os.getpid()]

    def acquire(self) -> None:
        """Take the lock, or raise `RunBusy` naming the live process that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):  # a stale lock is removed once, then taken
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                live = live_holders(self.path)
                if live:
                    raise RunBusy(
                        f"{self.path.parent / self.path.name[1:-5]}: being trained by another study process "
                        f"(pid {', '.join(map(str, live))}; lock {self.path})"
                    ) from None
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(" ".join(map(str, self.pids)))
            return
        raise RunBusy(f"{self.path}: could not take the lock (another process keeps taking it)")

    def add_holder(self, pid: int) -> None:
        """Name a child process (``prise fit``) in the lock: the run stays busy while it lives,
        even if the study process is killed."""
        self.pids.append(pid)
        tmp = self.path.with_name(self.path.name + f".{os.getpid()}.tmp")
        tmp.write_text(" ".join(map(str, self.pids)))
        os.replace(tmp, self.path)

    def release(self) -> None:
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()


def left_to_others(table: Path) -> str:
    """What a process that left its study's last runs to others prints."""
    return (
        "the runs left are being trained by other study processes; the last of them to finish "
        f"writes {table} (this process is done)"
    )


def share_work(
    steps: Sequence[Callable[[], T | None]], poll_s: float, leave_held: bool = False
) -> list[T] | None:
    """Every step done once by this process or another, their results in order.

    A step returns its result, ``None`` while it cannot start yet (it needs a stage I another
    process trains), or raises `RunBusy` while another process runs it; this process always takes
    the first step it can, and waits ``poll_s`` when every step left is held or not ready.

    Args:
        steps: the study's steps, in the order to take them.
        poll_s: seconds between looks at steps that are held or not ready.
        leave_held: return ``None`` once every step left is held by other processes, instead of
            waiting for them: the last of those to finish sees every result and writes the table,
            and this process is free for the next study (no core idles at an ablation's end).
    """
    results: dict[int, T] = {}
    left = list(range(len(steps)))
    seen: set[str] = set()
    while left:
        held = 0
        for i in left:
            try:
                out = steps[i]()
            except RunBusy as busy:
                if str(busy) not in seen:
                    print(f"busy: {busy}", flush=True)
                    seen.add(str(busy))
                held += 1
                continue
            if out is not None:
                results[i] = out
                left.remove(i)
                break
        else:
            if leave_held and held == len(left):
                return None
            time.sleep(poll_s)
    return [results[i] for i in range(len(steps))]
