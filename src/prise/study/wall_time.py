"""A study's wall time by phase (demos, pretrain, each method, tables), from the benchmark file
Snakemake writes for every job it runs (``.study/benchmarks/<job>.tsv``, its ``s`` column), and
inside each run, from the runs' own ``timing.json`` (`training/callbacks/run_timing.py`).

A run resumed after a kill times only its own part; a run restored from an archive, or found
finished, keeps the time of the job that made it, if that job ran here."""

from __future__ import annotations

import csv
import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from prise.core.phase_clock import TIMING_FILE
from prise.experiments.plan import Plan
from prise.report.bench_rates import bare_rates
from prise.study.layout import folder_of

BENCHMARKS = ".study/benchmarks"


def job_seconds(plan: Plan, job_id: str) -> float | None:
    """The wall time of a job's last run here, in seconds; ``None`` where it has none."""
    path = plan.root / BENCHMARKS / f"{job_id}.tsv"
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
        return float(rows[-1]["s"])
    except (OSError, KeyError, IndexError, ValueError):
        return None


def _duration(seconds: float) -> str:
    minutes, s = divmod(round(seconds), 60)
    h, m = divmod(minutes, 60)
    return f"{h} h {m:02d} min" if h else f"{m} min {s:02d} s"


def wall_time_table(plan: Plan) -> str:
    """Markdown: per phase, jobs finished of those planned, how many were timed, the median and
    the total of the timed ones, and what the unfinished ones would take one at a time at that
    median (an estimate: divide by the runs at once; a resumed run takes less)."""
    done = set(plan.done)
    groups: dict[str, list[str]] = defaultdict(list)
    for job in plan.jobs:
        groups[job.group or job.kind].append(job.id)
    lines = [
        "| phase | finished / planned | timed | median per job | total (timed) | left, one at a time |",
        "|---|---|---|---|---|---|",
    ]
    for group, ids in groups.items():
        times = [t for t in (job_seconds(plan, i) for i in ids) if t is not None]
        median = statistics.median(times) if times else None
        total = _duration(sum(times)) if times else "-"
        finished = sum(i in done for i in ids)
        left = "-" if median is None else _duration(median * (len(ids) - finished))
        shown = "-" if median is None else _duration(median)
        lines.append(f"| {group} | {finished} / {len(ids)} | {len(times)} | {shown} | {total} | {left} |")
    return "\n".join(lines) + "\n"


# the columns of the per-run table: a name and the timing.json phases it sums
RUN_COLUMNS: dict[str, tuple[str, ...]] = {
    "start-up": ("start-up", "fit start"),
    "data": ("data/load", "data/relabel"),
    "train steps": ("training steps",),
    "validation": ("validation",),
    "eval envs": ("eval/env construction",),
    "eval sim": ("eval/simulation",),
    "eval policy": ("eval/policy",),
    "eval video+other": ("eval/video", "eval/other"),
    "checkpoints": ("checkpoints",),
    "stage II": ("stage II",),
    "repr fit": ("representation fit",),
    "teardown": ("teardown",),
}


def run_timing(plan: Plan, job_id: str) -> dict[str, Any] | None:
    """A run's ``timing.json`` total (its segments summed), or ``None`` where it has none."""
    try:
        return dict(json.loads((folder_of(plan, job_id) / TIMING_FILE).read_text())["total"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def compute_bound(timing: dict[str, Any], rates: tuple[float, float]) -> float:
    """Seconds the run's work costs done bare: its environment steps at the bare stepping rate
    plus its training steps at the bare training rate (issue 31's definition)."""
    env_rate, train_rate = rates
    counts = timing["counts"]
    return counts.get("env_steps", 0) / env_rate + counts.get("train_steps", 0) / train_rate


def run_phase_table(plan: Plan, repo: Path | None = None) -> str:
    """Markdown: per method (and pretraining), the median seconds per run of each phase, the
    median wall time, the median environment and training steps a run took, and, where
    `bench/study.py` measured the method's bare rates (in ``repo``'s results/bench), the median
    compute bound and wall / bound."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    done = set(plan.done)  # a run in progress (or killed) has a timing.json too: its time so far
    for job in plan.jobs:
        if job.kind == "fit" and job.id in done and (timing := run_timing(plan, job.id)) is not None:
            groups[job.group or job.kind].append(timing)
    bench = bare_rates(repo) if repo is not None else None
    head = ["method", "runs", "wall", *RUN_COLUMNS, "env steps", "train steps", "bound", "wall / bound"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for group, runs in groups.items():
        cells = [group, str(len(runs)), f"{statistics.median(r['wall'] for r in runs):.0f}"]
        for phases in RUN_COLUMNS.values():
            cells.append(f"{statistics.median(sum(r['phases'].get(p, 0) for p in phases) for r in runs):.1f}")
        for count in ("env_steps", "train_steps"):
            cells.append(f"{statistics.median(r['counts'].get(count, 0) for r in runs):.0f}")
        if bench is not None and group in bench[1]:
            bounds = [compute_bound(r, bench[1][group]) for r in runs]
            ratios = [r["wall"] / b for r, b in zip(runs, bounds, strict=True) if b > 0]
            cells += [
                f"{statistics.median(bounds):.0f}",
                f"{statistics.median(ratios):.2f}" if ratios else "-",
            ]
        else:
            cells += ["-", "-"]
        lines.append("| " + " | ".join(cells) + " |")
    if bench is not None:
        lines.append(
            f"\nbound: a run's env steps and train steps at the bare rates `bench/study.py` measured "
            f"({bench[0].as_posix()}, one task's pool: an estimate for the others)"
        )
    return "\n".join(lines) + "\n"
