"""A study's wall time by phase (demos, pretrain, each method, tables), from the benchmark file
Snakemake writes for every job it runs (``.study/benchmarks/<job>.tsv``, its ``s`` column).

A run resumed after a kill times only its own part; a run restored from an archive, or found
finished, keeps the time of the job that made it, if that job ran here."""

from __future__ import annotations

import csv
import statistics
from collections import defaultdict

from prise.experiments.plan import Plan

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
    the total of the timed ones."""
    done = set(plan.done)
    groups: dict[str, list[str]] = defaultdict(list)
    for job in plan.jobs:
        groups[job.group or job.kind].append(job.id)
    lines = [
        "| phase | finished / planned | timed | median per job | total (timed) |",
        "|---|---|---|---|---|",
    ]
    for group, ids in groups.items():
        times = [t for t in (job_seconds(plan, i) for i in ids) if t is not None]
        median = _duration(statistics.median(times)) if times else "-"
        total = _duration(sum(times)) if times else "-"
        finished = sum(i in done for i in ids)
        lines.append(f"| {group} | {finished} / {len(ids)} | {len(times)} | {median} | {total} |")
    return "\n".join(lines) + "\n"
