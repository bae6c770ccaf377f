"""`prise-report RUN_DIRS...`: the paper's table from runs' ``eval/results.json`` files.

Rows are methods, columns tasks and their mean; each cell is the success rate in percent, mean
± std over seeds, under the two protocols side by side: the *best* evaluated checkpoint (the
paper's figure) / the *final* one. The best checkpoint of a run is its evaluation with the
highest mean success; its per-task rates are read there.

Then the statistics (`prise.report_stats`, rliable): mean and IQM over seeds x tasks with 95%
stratified bootstrap intervals, and the probability that PRISE improves on its alternatives.
Figures go beside the markdown: bars, interval estimates and success per task. Every run of one
report must have run the same protocol (episodes, evaluation seed, evaluated checkpoints).

    prise-report runs/metaworld_cpu/fewshot --out runs/metaworld_cpu/report.md
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from prise.atomic_write import write_text_atomic
from prise.closed_pipe import stops_quietly_on_closed_pipe
from prise.eval.results import RESULTS_FILE, ResultsFile
from prise.report_plots import bar_chart, interval_plot, per_task_plot
from prise.report_stats import BOOTSTRAP_REPS, ScoreGrid, aggregates, improvements, statistics_markdown

METHOD_LABELS = {
    "bc_scratch": "BC scratch",
    "bc_pretrained": "BC pretrained",
    "bc_pretrained_frozen": "BC pretrained (frozen)",
    "act": "ACT",
    "act_pretrained": "ACT pretrained",
    "prise_nobpe": "PRISE w/o BPE",
    "prise": "PRISE",
}
METHOD_ORDER = list(METHOD_LABELS)
# The paper's figures (Zheng et al., 2024; success %, 4 seeds, best of 10 checkpoints), by benchmark.
PAPER: dict[str, dict[str, float]] = {
    "metaworld": {"bc_scratch": 17.3, "bc_pretrained": 57.9, "act": 55.0, "act_pretrained": 59.3,
                  "prise_nobpe": 60.1, "prise": 66.8},
    "libero90": {"bc_scratch": 16.7, "act": 47.7, "prise": 54.2},
    "libero10": {"bc_scratch": 40.4, "bc_pretrained": 39.0, "act": 41.5, "act_pretrained": 42.0,
                 "prise_nobpe": 43.5, "prise": 52.7},
}  # fmt: skip


@dataclass
class RunResult:
    """One run's per-task success at its best and at its final evaluated checkpoint."""

    path: Path
    method: str
    seed: int
    episodes_per_task: int | None
    finished: bool
    eval_seed: int
    evaluations: int  # evaluated checkpoints of the training's schedule
    best: dict[str, float]
    final: dict[str, float]


def find_results(paths: Iterable[str | Path]) -> list[Path]:
    """``eval/results.json`` files in or under each path (a run folder or any folder above),
    sorted and each once: the order the folders come in (a study's plan, a shell glob) would
    otherwise change float sums, and so a rounded digit, and the bootstrap's resamples."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            found.append(p)
        elif (p / "eval" / RESULTS_FILE).is_file():
            found.append(p / "eval" / RESULTS_FILE)
        elif p.is_dir():
            found += p.rglob(f"eval/{RESULTS_FILE}")
        else:
            raise FileNotFoundError(f"{p}: no such run folder or results file")
    return [f for _, f in sorted({f.resolve(): f for f in found}.items())]


def load_run(path: Path) -> RunResult:
    """Read one results file (schema-checked; a clear error names the file and the key)."""
    results = ResultsFile.read(path)
    best, final = results.best(), results.final()
    return RunResult(
        path=path, method=results.method, seed=results.seed, episodes_per_task=results.episodes_per_task,
        finished=results.finished, eval_seed=results.eval_seed,
        evaluations=len(results.training_evaluations()), best={t: r.success_rate for t, r in best.tasks.items()},
        final={t: r.success_rate for t, r in final.tasks.items()},
    )  # fmt: skip


def seed_cell(values: Sequence[float]) -> str:
    if not values:
        return "-"
    v = 100 * np.asarray(values)
    return f"{v.mean():.1f} ± {v.std():.1f}" if len(v) > 1 else f"{v.mean():.1f}"


def summarize(runs: Sequence[RunResult]) -> tuple[list[str], list[str], dict]:
    """Methods, tasks and ``stats[method][task or 'mean'][protocol] -> per-seed values``."""
    tasks = sorted({t for r in runs for t in r.best})
    methods = sorted({r.method for r in runs}, key=lambda m: (METHOD_ORDER + [m]).index(m))
    stats: dict = {m: defaultdict(lambda: {"best": [], "final": []}) for m in methods}
    per_seed: dict = defaultdict(lambda: defaultdict(dict))  # (method, seed) -> protocol -> task -> v
    for r in runs:
        for proto in ("best", "final"):
            for t, v in getattr(r, proto).items():
                stats[r.method][t][proto].append(v)
                per_seed[(r.method, r.seed)][proto][t] = v
    for (method, _), protos in per_seed.items():
        for proto, by_task in protos.items():
            stats[method]["mean"][proto].append(float(np.mean(list(by_task.values()))))
    return methods, tasks, stats


MAX_TASK_COLUMNS = 10  # more tasks (LIBERO-90's 90) get the mean only; results.json keeps each
LONG_TASK_NAME = 24  # longer names (LIBERO's) become t1, t2, ... with a legend under the table


def markdown_table(runs: Sequence[RunResult], paper: str | None = None) -> str:
    """The method x task table, ``best / final`` in each cell, and the paper's figure for each
    method when ``paper`` names a benchmark of `PAPER`."""
    methods, tasks, stats = summarize(runs)
    seeds = {m: sorted({r.seed for r in runs if r.method == m}) for m in methods}
    legend = ""
    if len(tasks) > MAX_TASK_COLUMNS:
        legend = f"\n\nMean over {len(tasks)} tasks; each task's rate is in the runs' eval/results.json."
        tasks = []
    labels = [t.removesuffix("-v3") for t in tasks]
    if any(len(label) > LONG_TASK_NAME for label in labels):
        legend = "\n\n" + "; ".join(f"t{i + 1}: {t}" for i, t in enumerate(tasks)) + "."
        labels = [f"t{i + 1}" for i in range(len(tasks))]
    head = ["method", *labels, "mean", "seeds", *(["paper"] if paper else [])]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        cells = [
            f"{seed_cell(stats[m][t]['best'])} / {seed_cell(stats[m][t]['final'])}" for t in [*tasks, "mean"]
        ]
        cells[-1] = f"**{cells[-1]}**"
        ran = {t for r in runs if r.method == m for t in r.best}
        if tasks and len(ran) < len(tasks):  # a mean over fewer tasks is not comparable: say so
            cells[-1] += f" ({len(ran)} of {len(tasks)} tasks)"
        figure = [f"{PAPER[paper][m]:.1f}" if m in PAPER[paper] else "-"] if paper else []
        lines.append(
            f"| {METHOD_LABELS.get(m, m)} | " + " | ".join([*cells, str(len(seeds[m])), *figure]) + " |"
        )
    return "\n".join(lines) + legend


def check_protocol(runs: Sequence[RunResult]) -> None:
    """Every run of one report ran the same protocol (episodes per evaluation, evaluation seed,
    and, for finished runs, number of evaluated checkpoints), and each method, seed and task has
    one run: otherwise a `ValueError` names the file that differs."""
    for what, key, among in (
        ("episodes per task and evaluation", lambda r: r.episodes_per_task, runs),
        ("evaluation seed", lambda r: r.eval_seed, runs),
        ("evaluated checkpoints", lambda r: r.evaluations, [r for r in runs if r.finished]),
    ):
        values = Counter(key(r) for r in among)
        if len(values) > 1:
            usual = values.most_common(1)[0][0]
            odd = next(r for r in among if key(r) != usual)
            raise ValueError(
                f"{odd.path}: {what} {key(odd)}, but {values[usual]} other runs here have {usual}; "
                "a table compares one protocol: report these folders separately"
            )
    seen: dict[tuple[str, int, str], Path] = {}
    for r in runs:
        for t in r.best:
            first = seen.setdefault((r.method, r.seed, t), r.path)
            if first != r.path:
                raise ValueError(
                    f"{r.path}: a second result of {r.method}, seed {r.seed}, {t} (first: {first})"
                )


def _figure_paths(out: Path) -> list[Path]:
    """The figures `report` writes beside ``out``."""
    return [
        out.with_suffix(".png"),
        out.with_name(f"{out.stem}_intervals.png"),
        out.with_name(f"{out.stem}_tasks.png"),
    ]


def _image_link(figure: Path) -> str:
    """A figure's markdown link in the report beside it (also how `check_out_is_ours` knows a report)."""
    return f"![{figure.stem}]({figure.name})"


def check_out_is_ours(out: Path) -> None:
    """Refuse an ``out`` that would overwrite something `report` did not write: an existing file
    that is not a report (a report links its bar chart, ``![<stem>](<stem>.png)``), or, where there
    is no report yet, an existing file of a figure's name. A report of ours is remade in place."""
    if out.is_dir():
        raise ValueError(
            f"--out {out}: is a folder; give the markdown file to write, e.g. {out / 'report.md'}"
        )
    if out.exists():
        try:
            ours = _image_link(_figure_paths(out)[0]) in out.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            ours = False
        if not ours:
            raise ValueError(
                f"--out {out}: exists and is not a prise-report report; refusing to overwrite it "
                "(choose another --out, or move it away)"
            )
        return
    taken = [str(f) for f in _figure_paths(out) if f.exists()]
    if taken:
        raise ValueError(
            f"--out {out}: its figures would overwrite {', '.join(taken)}, which no report links; "
            "choose another --out, or move them away"
        )


def report(
    paths: Iterable[str | Path], out: Path | None = None, paper: str | None = None, reps: int = BOOTSTRAP_REPS
) -> str:
    """The markdown report of every results file under ``paths``: the per-task table, then
    rliable's aggregates (`prise.report_stats`) when a method has finished runs on every task.
    With ``out`` it is written there with its figures beside it (``<out>.png``: bars,
    ``<out>_intervals.png``, ``<out>_tasks.png``); ``paper`` adds the paper's figures."""
    if out is not None:
        check_out_is_ours(out)
    files = find_results(paths)
    if not files:
        raise FileNotFoundError(f"no eval/{RESULTS_FILE} under {', '.join(map(str, paths))}")
    runs = [load_run(f) for f in files]
    check_protocol(runs)
    text = markdown_table(runs, paper)
    unfinished = [str(r.path.parent.parent) for r in runs if not r.finished]
    if unfinished:
        text += "\n\nStill running or stopped early (their last evaluation is used): " + ", ".join(unfinished)
    episodes = sorted({r.episodes_per_task for r in runs}, key=str)
    checkpoints = sorted({r.evaluations for r in runs if r.finished})
    text += (
        f"\n\nSuccess %, best / final evaluated checkpoint, mean ± std over seeds; "
        f"{len(runs)} runs, episodes per task and evaluation: {', '.join(map(str, episodes))}; "
        f"evaluated checkpoints per finished run: {', '.join(map(str, checkpoints)) or '-'}."
    )
    methods, _, stats = summarize(runs)
    grid = ScoreGrid.of(runs, methods)
    figure = PAPER[paper] if paper else None
    agg = aggregates(grid, reps) if grid.methods else {}
    statistics = statistics_markdown(grid, agg, improvements(grid, reps=reps), METHOD_LABELS, figure, reps)
    if statistics:
        text += "\n\n" + statistics
    if out is not None:
        bars, intervals, tasks = _figure_paths(out)
        figures = [bar_chart(methods, lambda m, p: stats[m]["mean"][p], METHOD_LABELS, bars)]
        if statistics:
            figures.append(interval_plot(agg, METHOD_LABELS, intervals, figure))
            figures.append(per_task_plot(grid, METHOD_LABELS, tasks))
        images = "\n".join(map(_image_link, figures))
        write_text_atomic(out, text + f"\n\n{images}\n")
    return text


@stops_quietly_on_closed_pipe
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="prise-report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("runs", nargs="+", help="run folders, folders of runs, or results.json files")
    parser.add_argument(
        "--out",
        type=Path,
        help="write the table here (markdown) and its figures beside it (.png); a report written "
        "before is remade, any other existing file is refused",
    )
    parser.add_argument("--paper", choices=sorted(PAPER), help="add the paper's figure for each method")
    parser.add_argument(
        "--reps", type=int, default=BOOTSTRAP_REPS,
        help=f"bootstrap replications of the confidence intervals (default: {BOOTSTRAP_REPS}, rliable's)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.reps < 100:
        parser.error(f"--reps {args.reps}: need at least 100 bootstrap replications")
    try:
        print(report(args.runs, args.out, args.paper, args.reps))
    except (FileNotFoundError, ValueError) as err:
        print(f"prise-report: error: {err}", file=sys.stderr)
        return 1
    if args.out is not None:
        print(f"\nwritten: {args.out} and its figures beside it ({args.out.stem}*.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
