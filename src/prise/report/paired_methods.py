"""Two methods of one archive compared seed by seed: the mean difference in success, paired.

In the study every seed gives every method the same 5 demos, and every pretrained method the same
stage I, so two methods' runs of one (seed, task) share that seed's luck. P(X > Y)
(`prise.report.statistics`) compares every run of X with every run of Y as if they were
independent. This table pairs them instead. It
takes the mean over the (seed, task) cells both methods finished of ``X - Y``, in points, with a
95% stratified bootstrap interval: the seeds are resampled with replacement within each task, the
same draw for both, as `prise.report.paired_comparison` does for two archives. A difference is
called only where its interval excludes 0.

That the pair shares a seed's stage I and demos is checked, not assumed, where the runs are given:
per shared seed, the content hashes of the stage I (where both start from one) and of the demo
files (per task) that their results.json name (`shared_inputs`). The stage I is compared by its
weights and vocabulary where every run names them (`prise.eval.stage1_identity`: a retrained copy
in another run folder is the same), else by the checkpoint file's bytes, which also hold the run
folder and the code's hyperparameters: files that differ are then said so, not called other weights.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from prise.report.findings import differences_in_words
from prise.report.runs import PROTOCOL_LABELS, RunResult
from prise.report.statistics import (
    BOOTSTRAP_REPS,
    BOOTSTRAP_SEED,
    IMPROVEMENT_PAIRS,
    Interval,
    ScoreGrid,
    paired_difference,
)


def paired_method_differences(
    grid: ScoreGrid,
    pairs: Sequence[tuple[str, str]] = IMPROVEMENT_PAIRS,
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[dict[tuple[str, str], list[int]], dict[str, dict[tuple[str, str], Interval]]]:
    """Each pair's shared seeds, and ``[protocol][(x, y)]``: the mean of ``x - y`` over their
    (seed, task) cells with its interval (success fractions). Pairs without a shared seed are left out."""
    shared: dict[tuple[str, str], list[int]] = {}
    out: dict[str, dict[tuple[str, str], Interval]] = {p: {} for p in grid.protocols}
    for x, y in pairs:
        seeds = sorted(set(grid.seeds.get(x, [])) & set(grid.seeds.get(y, [])))
        if not seeds:
            continue
        shared[(x, y)] = seeds
        for p in grid.protocols:
            a, b = grid.cells(x, seeds, grid.tasks, p), grid.cells(y, seeds, grid.tasks, p)
            out[p][(x, y)] = paired_difference(a, b, reps, seed)
    return shared, out


def shared_inputs(
    runs: Sequence[RunResult], x: str, y: str, seeds: Sequence[int], tasks: Sequence[str]
) -> str:
    """Whether ``x`` and ``y`` started each shared seed from the same stage-I checkpoint (where
    both start from one) and the same demo files, by the content hashes their runs name: a table
    cell ("same stage I and demos: 8 of 8", or the seeds that differ; "-" where no run names them)."""
    by = {(r.method, r.seed, t): r for r in runs if r.finished for t in r.best}
    pairs = {
        s: [(by[(x, s, t)], by[(y, s, t)]) for t in tasks if (x, s, t) in by and (y, s, t) in by]
        for s in seeds
    }
    named = [s for s, cells in pairs.items() if cells and all(a.data and b.data for a, b in cells)]
    if not named:
        return "-"
    runs_named = [r for s in named for pair in pairs[s] for r in pair]
    stage1 = all(r.stage1 for r in runs_named)
    by_weights = stage1 and all(r.stage1_weights for r in runs_named)

    def identity(r: RunResult) -> str | None:
        return r.stage1_weights if by_weights else r.stage1

    demos = {s for s in named if any(a.data != b.data for a, b in pairs[s])}
    models = {s for s in named if stage1 and len({identity(r) for pair in pairs[s] for r in pair}) > 1}
    if not demos | models:
        return f"same {'stage I and demos' if stage1 else 'demos'}: {len(named)} of {len(seeds)}"
    differ = sorted(demos | models)
    seeds_text = f"seed{'s' * (len(differ) > 1)} {', '.join(map(str, differ))} (of {len(seeds)})"
    if not demos:
        if not by_weights:  # older runs name the file's bytes only
            return f"**stage-I files differ** (weights not named by every run) for {seeds_text}"
        return f"**stage I differs** for {seeds_text}"
    return f"**{'stage I and demos' if models else 'demos'} differ** for {seeds_text}"


def paired_methods_markdown(
    grid: ScoreGrid,
    labels: Mapping[str, str],
    reps: int = BOOTSTRAP_REPS,
    runs: Sequence[RunResult] | None = None,
) -> str:
    """The table of `paired_method_differences` and its plain reading; empty without a pair. With
    ``runs``, a column says whether each pair's seeds share their inputs (`shared_inputs`)."""
    shared, diffs = paired_method_differences(grid, reps=reps)
    if not shared:
        return ""
    protocols = grid.protocols
    name = lambda m: labels.get(m, m)  # noqa: E731
    checked = ["inputs, by hash"] if runs is not None else []
    lines = [
        "| X - Y, paired by seed | "
        + " | ".join([*(PROTOCOL_LABELS[p] for p in protocols), "seeds", *checked])
        + " |",
        "|---|" + "---|" * (len(protocols) + 1 + len(checked)),
    ]
    reading = []
    for (x, y), seeds in shared.items():
        cells = [*(diffs[p][(x, y)].points() for p in protocols), str(len(seeds))]
        if runs is not None:
            cells.append(shared_inputs(runs, x, y, seeds, grid.tasks))
        lines.append(f"| {name(x)} - {name(y)} | " + " | ".join(cells) + " |")
        said = differences_in_words({p: diffs[p][(x, y)] for p in protocols}, len(seeds))
        reading.append(f"- {name(x)} against {name(y)} ({len(seeds)} shared seeds): {said}.")
    notes = (
        "Paired difference: the mean over the (seed, task) cells both methods finished of X - Y, in "
        "points of success, [95% stratified bootstrap CI] with the same seed draw for both (each seed "
        "gives both the same demos, and the same stage I where both start from one, so its luck "
        f"cancels); {reps} replications. "
        + (
            "The last column checks that sharing: the seeds whose runs name the same stage-I checkpoint "
            "and demo files (content hashes in results.json). "
            if runs is not None
            else ""
        )
        + "Read plainly (a difference is called only where the interval excludes 0):"
    )
    return "\n".join(lines) + "\n\n" + notes + "\n\n" + "\n".join(reading)
