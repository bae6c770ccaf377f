"""An ablation's table: one row per value of the study flag (`prise.experiments.ablations`), with
intervals, success per task and each value paired by seed with the study's default.

The study writes it under ``<root>/ablations/<name>.md`` once every run of the ablation is in
(`prise.study.tables`); it reads only the runs' archived results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prise.report.paired_values import paired_values_markdown
from prise.report.runs import (
    PROTOCOL_LABELS,
    complete_seeds,
    find_results,
    load_run,
    protocols_of,
    protocols_phrase,
    seed_count,
)
from prise.report.statistics import BOOTSTRAP_REPS, ScoreGrid, aggregates
from prise.report.tables import MAX_TASK_COLUMNS, seed_cell, summarize


def ablation_table(
    name: str,
    about: str,
    rows: dict[str, list[Path]],
    method: str = "prise",
    zetas: dict[str, list[float]] | None = None,
    reps: int = BOOTSTRAP_REPS,
    default: str | None = None,
) -> str:
    """One row per value: mean success over tasks (mean ± std over seeds), the IQM over seeds x
    tasks with its 95% stratified bootstrap interval (`prise.report.statistics`), best and final, and
    with ``zetas`` the stage-I code-collapse zeta of each value (mean over its seeds); then, for
    up to `MAX_TASK_COLUMNS` tasks, each value's success per task (mean ± std over seeds); then,
    with ``default`` (the study's value), each other value against it paired by seed
    (`prise.report.paired_values`)."""
    loaded = {value: [load_run(f) for f in find_results(folders)] for value, folders in rows.items()}
    protocols = protocols_of([r for runs in loaded.values() for r in runs])
    labels = [PROTOCOL_LABELS[p] for p in protocols]
    head = [
        name,
        f"mean success % ({' / '.join(labels)})",
        *(f"IQM {label} [95% CI]" for label in labels),
        *(["zeta (stage I)"] if zetas is not None else []),
        "seeds",
        "runs",
    ]
    title = about if about.endswith((".", "?", "!")) else f"{about}."
    lines = [f"Ablation `{name}`: {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    per_task: dict[str, dict] = {}  # value -> task -> protocol -> per-seed values
    methods: dict[str, str] = {}
    for value, runs in loaded.items():
        # a value may rename the method (a frozen BC encoder is `bc_pretrained_frozen`): its runs'
        method = method if not runs or any(r.method == method for r in runs) else runs[0].method
        methods[value] = method
        _, value_tasks, stats = summarize(runs, protocols)
        seeds = seed_count(
            {r.seed for r in runs if r.method == method}, complete_seeds(runs, value_tasks).get(method, [])
        )
        per_task[value] = stats.get(method, {})
        cell = " / ".join(seed_cell(stats[method]["mean"][p]) for p in protocols) if runs else "-"
        grid = ScoreGrid.of(runs, [method], protocols)
        agg = aggregates(grid, reps) if grid.methods else {}
        iqm = [agg[p][method]["iqm"].percent() if agg else "-" for p in protocols]
        zeta = [f"{np.mean(zetas[value]):.3f}" if zetas.get(value) else "-"] if zetas is not None else []
        lines.append(f"| {value} | {cell} | " + " | ".join([*iqm, *zeta]) + f" | {seeds} | {len(runs)} |")
    tasks = sorted({t for by_task in per_task.values() for t in by_task if t != "mean"})
    if tasks and len(tasks) <= MAX_TASK_COLUMNS:
        lines += [
            "",
            "| " + " | ".join([name, *(t.removesuffix("-v3") for t in tasks)]) + " |",
            "|" + "---|" * (len(tasks) + 1),
        ]
        for value, by_task in per_task.items():
            cells = [
                " / ".join(seed_cell(by_task[t][p]) if t in by_task else "-" for p in protocols)
                for t in tasks
            ]
            lines.append(f"| {value} | " + " | ".join(cells) + " |")
        lines += ["", f"Per task: success %, {protocols_phrase(protocols)}, mean ± std over seeds."]
    paired = paired_values_markdown(name, loaded, methods, default, protocols, reps) if default else ""
    return "\n".join(lines) + ("\n\n" + paired if paired else "")
