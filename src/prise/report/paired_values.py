"""An ablation's values against its default, paired by seed: what one setting moved, with its interval.

An ablation's rows are unpaired summaries (each value's mean and IQM over its own seeds). The
value's effect is sharper paired: each seed gives every value the same stage I, demos and
training randomness except what the value itself changes (its own stage I, its demo draw), so
``value - default`` over the (seed, task) cells both finished, with a stratified bootstrap
interval (seeds resampled within each task, the same draw for both), cancels the seed's luck, as
`prise.report.paired_methods` does for two methods. A value may rename the method (ACT
pretrained fine-tuned is ``act_pretrained_finetuned``), so each value names its own. This is the
before / after of issue 32's fidelity fixes: the earlier choice is a value, the fix the default.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from prise.report.findings import differences_in_words
from prise.report.runs import PROTOCOL_LABELS, RunResult
from prise.report.statistics import BOOTSTRAP_REPS, BOOTSTRAP_SEED, Interval, ScoreGrid, paired_difference


def value_differences(
    runs: Mapping[str, Sequence[RunResult]],
    methods: Mapping[str, str],
    default: str,
    protocols: Sequence[str],
    reps: int = BOOTSTRAP_REPS,
) -> dict[str, tuple[list[int], list[str], dict[str, Interval]]]:
    """For each value but ``default`` that shares a finished seed with it: the shared seeds, the
    shared tasks, and ``[protocol]`` the mean of ``value - default`` with its interval.

    Args:
        runs: value -> its runs.
        methods: value -> the method name its runs carry.
        default: the value the study uses.
        protocols: the figures to compare (best, selected, final).
        reps: bootstrap replications.
    """
    if default not in runs:
        return {}
    that = ScoreGrid.of(runs[default], [methods[default]], protocols)
    out: dict[str, tuple[list[int], list[str], dict[str, Interval]]] = {}
    for value, value_runs in runs.items():
        if value == default:
            continue
        this = ScoreGrid.of(value_runs, [methods[value]], protocols)
        seeds = sorted(set(this.seeds.get(methods[value], [])) & set(that.seeds.get(methods[default], [])))
        tasks = [t for t in this.tasks if t in that.tasks]
        if not seeds or not tasks:
            continue
        out[value] = (
            seeds,
            tasks,
            {
                p: paired_difference(
                    this.cells(methods[value], seeds, tasks, p),
                    that.cells(methods[default], seeds, tasks, p),
                    reps,
                    BOOTSTRAP_SEED,
                )
                for p in protocols
            },
        )
    return out


def paired_values_markdown(
    name: str,
    runs: Mapping[str, Sequence[RunResult]],
    methods: Mapping[str, str],
    default: str,
    protocols: Sequence[str],
    reps: int = BOOTSTRAP_REPS,
) -> str:
    """The table of `value_differences` and its plain reading; empty where no value pairs."""
    diffs = value_differences(runs, methods, default, protocols, reps)
    if not diffs:
        return ""
    labels = [PROTOCOL_LABELS[p] for p in protocols]
    lines = [
        f"| {name}: value - {default}, paired by seed | " + " | ".join(labels) + " | seeds | tasks |",
        "|---|" + "---|" * (len(labels) + 2),
    ]
    reading = []
    for value, (seeds, tasks, by_protocol) in diffs.items():
        cells = [by_protocol[p].points() for p in protocols]
        lines.append(f"| {value} - {default} | " + " | ".join(cells) + f" | {len(seeds)} | {len(tasks)} |")
        said = differences_in_words({p: by_protocol[p] for p in protocols}, len(seeds))
        reading.append(f"- {value} against {default} ({len(seeds)} shared seeds): {said}.")
    note = (
        "Paired difference: the mean over the (seed, task) cells both values finished of value - "
        f"{default}, in points of success, [95% stratified bootstrap CI] with the same seed draw for "
        f"both (a seed gives both its stage I and demos, except what the value itself changes); "
        f"{reps} replications. Read plainly (called only where the interval excludes 0):"
    )
    return "\n".join(lines) + "\n\n" + note + "\n\n" + "\n".join(reading)
