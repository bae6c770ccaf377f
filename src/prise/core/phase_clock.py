"""`PhaseClock`: where a run's wall time goes, by phase, and what it counted meanwhile.

One clock per process (`RUN_CLOCK`), like a profiler: the parts that do the work (the datamodule's
loading, the env pool, the rollout loop, the checkpoint writer) add to it without knowing about
each other, and the run writes it out at its end (`training/callbacks/run_timing.py`).

Phases are exclusive: time measured inside another phase (a checkpoint written during stage II,
the simulation inside an evaluation) counts for the inner one only, so the phases of a window add
up to its wall time. Marks cut the process into windows (start-up, fit start, training, teardown);
what no phase measured inside a window is that window's own time (the training steps, for one).
"""

from __future__ import annotations

import json
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

TIMING_FILE = "timing.json"  # in a run folder: its wall time by phase


class PhaseClock:
    """Exclusive seconds per phase, counts (steps, episodes) and marks, over the process's life."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget everything and start again now (a process that runs several fits, as tests do)."""
        self.started = time.perf_counter()  # `prise` imports this module first: about the process's start
        self.seconds: defaultdict[str, float] = defaultdict(float)
        self.counts: Counter[str] = Counter()
        self.marks: dict[str, tuple[float, float]] = {}  # moment -> (perf_counter, measured so far)
        self._measured = 0.0  # sum of every phase's seconds
        # open phases, innermost last: [name, start, seconds taken by the phases inside it]
        self._open: list[list[Any]] = []

    @contextmanager
    def measure(self, phase: str) -> Iterator[None]:
        """Add the wall time of the ``with`` block, less the phases measured inside it, to ``phase``
        (also when it raises)."""
        self.begin(phase)
        try:
            yield
        finally:
            self.end(phase)

    def begin(self, phase: str) -> None:
        """Start ``phase`` where a ``with`` block cannot span it (between two Lightning hooks)."""
        self._open.append([phase, time.perf_counter(), 0.0])

    def end(self, phase: str) -> None:
        """End the innermost open phase, which must be ``phase``."""
        name, start, inner = self._open.pop()
        if name != phase:
            raise RuntimeError(f"PhaseClock.end({phase!r}) while {name!r} is the innermost open phase")
        elapsed = time.perf_counter() - start
        self.seconds[phase] += elapsed - inner
        self._measured += elapsed - inner
        if self._open:
            self._open[-1][2] += elapsed

    def count(self, what: str, n: int = 1) -> None:
        """Count ``n`` more of ``what`` (``env_steps``, ``evaluations``)."""
        self.counts[what] += n

    def mark(self, moment: str) -> None:
        """Remember now as ``moment`` (``fit_setup``, ``train_start``, ``train_end``)."""
        self.marks[moment] = (time.perf_counter(), self._measured)

    def unmeasured(self, since: str, until: str | None = None) -> float:
        """Seconds between two marks (``started``: the clock's start; ``until`` default: now) that
        no phase measured."""
        t0, m0 = (self.started, 0.0) if since == "started" else self.marks[since]
        t1, m1 = self.marks[until] if until else (time.perf_counter(), self._measured)
        return max(0.0, (t1 - t0) - (m1 - m0))


RUN_CLOCK = PhaseClock()


WINDOWS = {  # the phase that is a window's own time, between two marks
    "start-up": ("started", "fit_setup"),
    "fit start": ("fit_setup", "train_start"),
    "training steps": ("train_start", "train_end"),
}


def segment(clock: PhaseClock, train_steps: int, ended: str = "end") -> dict[str, Any]:
    """The clock's phases since it started, to now: the window it is in (``training steps`` while
    training) runs to now, ``teardown`` from ``train_end``. ``ended`` says where the segment was
    written: ``end`` (the fit's teardown) or ``checkpoint`` (a process that may yet be killed)."""
    phases: dict[str, float] = {}
    for name, (a, b) in WINDOWS.items():
        if b in clock.marks:
            phases[name] = clock.unmeasured(a, b)
        elif a == "started" or a in clock.marks:  # the window it is in, to now; later ones not yet
            phases[name] = clock.unmeasured(a)
            break
    phases |= {name: s for name, s in sorted(clock.seconds.items())}
    if "train_end" in clock.marks:
        phases["teardown"] = clock.unmeasured("train_end")
    counts = dict(sorted(clock.counts.items())) | {"train_steps": train_steps}
    rounded = {k: round(v, 3) for k, v in phases.items()}
    return {"wall": round(sum(phases.values()), 3), "phases": rounded, "counts": counts, "ended": ended}


def read_segments(path: Path) -> list[dict[str, Any]]:
    """``path``'s segments, one per process that ran the run; ``[]`` for a missing or unreadable
    file (it is then started again)."""
    try:
        segments = json.loads(path.read_text())["segments"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return list(segments) if isinstance(segments, list) else []


def add_segment(path: Path, new: dict[str, Any]) -> dict[str, Any]:
    """``path``'s segments with ``new`` after them."""
    return timing_file(read_segments(path) + [new])


def timing_file(segments: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``timing.json`` of ``segments``: them and their ``total`` (summed)."""
    total: dict[str, Any] = {"wall": 0.0, "phases": {}, "counts": {}}
    for s in segments:
        total["wall"] = round(total["wall"] + s["wall"], 3)
        for key in ("phases", "counts"):
            for name, value in s[key].items():
                total[key][name] = round(total[key].get(name, 0) + value, 3)
    return {"version": 1, "segments": segments, "total": total}
