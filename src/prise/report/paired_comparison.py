"""Two archives of the same methods side by side, paired run by run: what one change (an observation
option such as the goal hidden, another machine, another code version) does to each method.

The runs pair by (method, seed, task): for each method the seeds that finished every task in both
archives. Per figure (best / selected / final) the table gives each archive's mean success and
their difference, the mean over the paired (seed, task) cells of ``this - that``, with a 95%
stratified bootstrap interval (seeds resampled with replacement within each task, both archives
with the same draw, so the seed's shared randomness cancels), as `prise.report.statistics` does
for one archive. A difference is called only where its interval excludes 0, and never from one
seed (whose bootstrap resamples nothing).

    prise-report results/cpu_goal_hidden/fewshot --against results/cpu/fewshot \\
        --labels "goal hidden" "full state"
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from prise.report.findings import HIGHER, LOWER, UNCALLED, join_words, verdict
from prise.report.runs import PROTOCOL_LABELS, RunResult, protocols_of
from prise.report.statistics import (
    BOOTSTRAP_REPS,
    BOOTSTRAP_SEED,
    Interval,
    ScoreGrid,
    paired_difference,
)

# what an unlabelled paired table calls the report's runs and the other archive
DEFAULT_LABELS = ("these runs", "--against")


def _paired_scores(
    this: ScoreGrid, that: ScoreGrid, method: str, tasks: Sequence[str], protocol: str
) -> tuple[list[int], np.ndarray, np.ndarray]:
    seeds = sorted(set(this.seeds.get(method, [])) & set(that.seeds.get(method, [])))
    return seeds, this.cells(method, seeds, tasks, protocol), that.cells(method, seeds, tasks, protocol)


def paired_differences(
    this_runs: Sequence[RunResult],
    that_runs: Sequence[RunResult],
    methods: Sequence[str],
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[list[str], dict[str, list[int]], dict[str, dict[str, tuple[float, float, Interval]]]]:
    """The tasks both archives ran, each method's paired seeds, and ``[method][protocol]``: (this
    mean, that mean, this - that with its interval); methods with no paired seed are left out."""
    protocols = protocols_of([*this_runs, *that_runs])
    this = ScoreGrid.of(this_runs, methods, protocols)
    that = ScoreGrid.of(that_runs, methods, protocols)
    tasks = [t for t in this.tasks if t in that.tasks]
    seeds: dict[str, list[int]] = {}
    out: dict[str, dict[str, tuple[float, float, Interval]]] = {}
    for m in methods:
        if m not in this.seeds or m not in that.seeds or not tasks:
            continue
        for p in protocols:
            paired, a, b = _paired_scores(this, that, m, tasks, p)
            if not paired:
                break
            out.setdefault(m, {})[p] = (float(a.mean()), float(b.mean()), paired_difference(a, b, reps, seed))
            seeds[m] = paired
    return tasks, seeds, out


def paired_markdown(
    this_runs: Sequence[RunResult],
    that_runs: Sequence[RunResult],
    labels: tuple[str, str],
    methods: Sequence[str],
    method_labels: Mapping[str, str],
    reps: int = BOOTSTRAP_REPS,
) -> str:
    """The paired table of ``this_runs`` against ``that_runs`` (``labels``: what each archive is)
    and its reading in words; a line saying so when no method has a paired seed."""
    tasks, seeds, diffs = paired_differences(this_runs, that_runs, methods, reps)
    this_label, that_label = labels
    if not diffs:
        return f"{this_label} against {that_label}: no method finished every task at one seed in both."
    protocols = list(next(iter(diffs.values())))
    figures = " / ".join(PROTOCOL_LABELS[p] for p in protocols)
    head = ["method", "seeds", f"{this_label} ({figures})", f"{that_label} ({figures})"]
    head += [f"{this_label} - {that_label}: {PROTOCOL_LABELS[p]}" for p in protocols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    reading = []
    for m, by_protocol in diffs.items():
        ours = " / ".join(f"{100 * by_protocol[p][0]:.1f}" for p in protocols)
        theirs = " / ".join(f"{100 * by_protocol[p][1]:.1f}" for p in protocols)
        cells = [by_protocol[p][2].points() for p in protocols]
        name = method_labels.get(m, m)
        lines.append(f"| {name} | {len(seeds[m])} | {ours} | {theirs} | " + " | ".join(cells) + " |")
        verdicts = {p: verdict(by_protocol[p][2], 0.0, seeds=len(seeds[m])) for p in protocols}
        if set(verdicts.values()) == {UNCALLED}:
            reading.append(f"- {name}: {UNCALLED}.")
            continue
        called = {
            word: [PROTOCOL_LABELS[p] for p in protocols if verdicts[p] == word] for word in (LOWER, HIGHER)
        }
        said = [f"{word} under {join_words(f)}" for word, f in called.items() if f]
        reading.append(
            f"- {name}: "
            + (f"{this_label} scores {'; '.join(said)}" if said else "no difference detected")
            + "."
        )
    seeds_used = sorted({s for v in seeds.values() for s in v})
    note = (
        f"Success %, mean over the paired runs (seeds {', '.join(map(str, seeds_used))} x {len(tasks)} "
        f"tasks) of each archive, and their difference in points, [95% stratified bootstrap CI, seeds "
        f"resampled within each task, the same draw for both]; {reps} replications."
    )
    return (
        "\n".join(lines)
        + "\n\n"
        + note
        + f"\n\nRead plainly ({this_label} against {that_label}; called only where the interval "
        "excludes 0):\n\n" + "\n".join(reading)
    )
