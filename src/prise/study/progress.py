"""A long study's progress: its expected wall time before it starts, then one line per finished
run (runs done / total, elapsed, remaining).

Each run's expected time is the median of the study's own recorded runs of that kind (``pretrain``,
``demos`` or a method's name), kept in ``<root>/timings.json`` (``{kind: {run: seconds}}``) so a
resumed study knows them, and until there is one, the scale's measured figure
(`prise.study.study.Scale.expected_s`). A resumed run's time is not recorded (it covers part of a run).
A file of the earlier format (``{kind: [seconds, ...]}``, times without their runs) is read with
its times under placeholder names (``#1``, ``#2``, ...: `UNATTRIBUTED`).
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from prise.core.atomic_write import write_text_atomic

TIMINGS_FILE = "timings.json"
UNATTRIBUTED = "#"  # name prefix of a time whose run is unknown (a file of the earlier format)


def duration(seconds: float) -> str:
    """``1 h 05 min``, ``12 min 30 s`` or ``45 s``."""
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"


def read_timings(path: Path) -> dict[str, dict[str, float]]:
    """A study's ``timings.json`` as ``{kind: {run name: seconds}}`` (``{}`` when there is none);
    a file of the earlier format gets placeholder run names (`UNATTRIBUTED`)."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
        return {
            str(k): {str(n): float(v) for n, v in vs.items()}
            if isinstance(vs, dict)
            else {f"{UNATTRIBUTED}{i}": float(v) for i, v in enumerate(vs, 1)}
            for k, vs in data.items()
        }
    except (json.JSONDecodeError, AttributeError, TypeError, ValueError) as err:
        raise ValueError(f"{path}: not a study timings file ({err}); move it away to start afresh") from err


@dataclass
class PlannedRun:
    """One run of the study: ``key`` its kind (``pretrain``, ``demos`` or a method), ``name``
    unique within the study, ``done`` when its output is already complete."""

    key: str
    name: str
    done: bool = False


class StudyProgress:
    """Tracks a study's planned runs and its timings.

    Args:
        runs: every run of the study, in order, those already complete marked ``done``.
        root: the study's folder (its ``timings.json`` is read and updated).
        expected_s: seconds per run by kind when the study has no timing of its own yet.
        processes: how many study processes share the study now (the remaining time is divided
            among them); default: this one alone.
    """

    def __init__(
        self, runs: list[PlannedRun], root: Path, expected_s: Mapping[str, float],
        processes: Callable[[], int] | None = None,
    ) -> None:  # fmt: skip
        self.processes = processes or (lambda: 1)
        self.runs = {r.name: r for r in runs}
        self.path = root / TIMINGS_FILE
        self.expected_s = dict(expected_s)
        self.timings: dict[str, dict[str, float]] = read_timings(self.path)
        self.start = time.perf_counter()

    def expected(self, key: str) -> float | None:
        """Seconds one run of kind ``key`` is expected to take (``None``: no figure yet)."""
        if self.timings.get(key):
            return statistics.median(self.timings[key].values())
        return self.expected_s.get(key)

    def remaining(self) -> tuple[float, int]:
        """Expected seconds of the runs still to do, and how many of them have no figure."""
        left = [self.expected(r.key) for r in self.runs.values() if not r.done]
        return sum(v for v in left if v is not None), sum(v is None for v in left)

    def _remaining_text(self) -> str:
        seconds, unknown = self.remaining()
        n = max(self.processes(), 1)
        return (
            f"~{duration(seconds / n)}"
            + (f" + {unknown} runs not timed yet" if unknown else "")
            + (f" (shared by {n} study processes)" if n > 1 else "")
        )

    def announce(self) -> str:
        """The line printed before the study starts."""
        done = sum(r.done for r in self.runs.values())
        kinds: dict[str, int] = {}
        for r in self.runs.values():
            if not r.done:
                kinds[r.key] = kinds.get(r.key, 0) + 1
        per_kind = ", ".join(
            f"{n} {k} x {duration(e) if (e := self.expected(k)) is not None else '?'}"
            for k, n in kinds.items()
        )
        return (
            f"study: {len(self.runs)} runs, {done} already done; expected wall time {self._remaining_text()}"
            + (f" ({per_kind})" if per_kind else "")
        )

    def finished(self, name: str, seconds: float, resumed: bool, elsewhere: bool = False) -> str:
        """Mark a run done, record its time (a full run here only; ``elsewhere``: another study
        process ran it) and return the progress line."""
        run = self.runs.get(name)
        if run is None:  # not planned (an ablation's or choice's run): nothing to count
            return ""
        if run.done and elsewhere:  # found finished again: nothing new to count
            return ""
        was_done, run.done = run.done, True
        if not was_done and not resumed and not elsewhere:
            # another study process on the same root may have added some
            self.timings = read_timings(self.path)
            self.timings.setdefault(run.key, {})[name] = round(seconds, 1)
            write_text_atomic(self.path, json.dumps(self.timings, indent=1, sort_keys=True))
        done = sum(r.done for r in self.runs.values())
        return (
            f"[{done}/{len(self.runs)}] {name} ({'skipped' if was_done else 'by another study process' if elsewhere else duration(seconds)}) · "
            f"elapsed {duration(time.perf_counter() - self.start)} · remaining {self._remaining_text()}"
        )

    def timed(self, key: str) -> list[float]:
        """Recorded seconds of this plan's finished runs of kind ``key``: each run's own, and times
        of unknown runs (`UNATTRIBUTED`) for as many finished runs of the kind as have none."""
        recorded = self.timings.get(key, {})
        finished = [r.name for r in self.runs.values() if r.key == key and r.done]
        own = [recorded[n] for n in finished if n in recorded]
        unknown = [v for n, v in recorded.items() if n.startswith(UNATTRIBUTED)]
        return own + unknown[: len(finished) - len(own)]
