"""The report of a study: the per-task table (best / final checkpoint, or best / selected / final
on test episodes, mean ± std over seeds),
rliable's statistics and the figures, from runs' ``eval/results.json`` files. `prise-report`
(`prise.cli.report`) is its command line; its help says what each part means."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from prise.core.atomic_write import write_text_atomic
from prise.eval.results import RESULTS_FILE
from prise.experiments.methods import method_labels
from prise.report.cost_table import cost_table
from prise.report.figure_files import FigureFiles, check_out_is_ours
from prise.report.figures import bar_chart, interval_plot, per_task_plot, tokens_plot
from prise.report.findings import plain_reading
from prise.report.paired_comparison import DEFAULT_LABELS, paired_markdown
from prise.report.paired_methods import paired_methods_markdown
from prise.report.runs import (
    TEST_PROTOCOLS,
    RunResult,
    complete_seeds,
    find_results,
    load_run,
    protocols_of,
    protocols_phrase,
    seed_count,
    seeds_phrase,
)
from prise.report.statistics import BOOTSTRAP_REPS, ScoreGrid, aggregates, improvements, statistics_markdown

# The paper's figures (Zheng et al., 2024; success %, 4 seeds, best of 10 checkpoints), by benchmark.
PAPER: dict[str, dict[str, float]] = {
    "metaworld": {
        "bc_scratch": 17.3,
        "bc_pretrained": 57.9,
        "act": 55.0,
        "act_pretrained": 59.3,
        "prise_nobpe": 60.1,
        "prise": 66.8,
    },
    "libero90": {"bc_scratch": 16.7, "act": 47.7, "prise": 54.2},
    "libero10": {
        "bc_scratch": 40.4,
        "bc_pretrained": 39.0,
        "act": 41.5,
        "act_pretrained": 42.0,
        "prise_nobpe": 43.5,
        "prise": 52.7,
    },
}


def seed_cell(values: Sequence[float]) -> str:
    if not values:
        return "-"
    v = 100 * np.asarray(values)
    return f"{v.mean():.1f} ± {v.std():.1f}" if len(v) > 1 else f"{v.mean():.1f}"


def summarize(
    runs: Sequence[RunResult], protocols: Sequence[str] | None = None
) -> tuple[list[str], list[str], dict]:
    """Methods, tasks and ``stats[method][task or 'mean'][protocol] -> per-seed values``, for
    ``protocols`` (default: `protocols_of` the runs).

    A seed's mean enters ``'mean'`` only once it has finished every task of ``runs``: a mean over
    the tasks each seed happens to have finished is not one figure. A method none of whose seeds
    has them all yet keeps the means of its seeds' tasks so far; `complete_seeds` says which case
    a method is in."""
    tasks = sorted({t for r in runs for t in r.best})
    methods = sorted({r.method for r in runs}, key=lambda m: [*method_labels(), m].index(m))
    protocols = protocols or protocols_of(runs)
    stats: dict = {m: defaultdict(lambda: {p: [] for p in protocols}) for m in methods}
    per_seed: dict = defaultdict(lambda: defaultdict(dict))  # (method, seed) -> protocol -> task -> v
    for r in runs:
        for proto in protocols:
            for t, v in getattr(r, proto).items():
                stats[r.method][t][proto].append(v)
                per_seed[(r.method, r.seed)][proto][t] = v
    complete = complete_seeds(runs, tasks)
    for (method, seed), protos in per_seed.items():
        if complete[method] and seed not in complete[method]:
            continue
        for proto, by_task in protos.items():
            stats[method]["mean"][proto].append(float(np.mean(list(by_task.values()))))
    return methods, tasks, stats


MAX_TASK_COLUMNS = 10  # more tasks (LIBERO-90's 90) get the mean only; results.json keeps each
LONG_TASK_NAME = 24  # longer names (LIBERO's) become t1, t2, ... with a legend under the table


def markdown_table(runs: Sequence[RunResult], paper: str | None = None) -> str:
    """The method x task table, ``best / final`` (or ``best / selected / final`` on test episodes)
    in each cell, and the paper's figure for each method when ``paper`` names a benchmark of `PAPER`."""
    methods, tasks, stats = summarize(runs)
    protocols = protocols_of(runs)
    seeds = {m: {r.seed for r in runs if r.method == m} for m in methods}
    complete = complete_seeds(runs, tasks)
    partial = any(complete[m] and len(complete[m]) < len(seeds[m]) for m in methods)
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
        cells = [" / ".join(seed_cell(stats[m][t][p]) for p in protocols) for t in [*tasks, "mean"]]
        cells[-1] = f"**{cells[-1]}**"
        ran = {t for r in runs if r.method == m for t in r.best}
        if tasks and len(ran) < len(tasks):  # a mean over fewer tasks is not comparable: say so
            cells[-1] += f" ({len(ran)} of {len(tasks)} tasks)"
        elif not complete[m]:
            cells[-1] += f" (no seed has all {len(tasks) or 'the'} tasks yet)"
        n_seeds = seed_count(seeds[m], complete[m])
        figure = [f"{PAPER[paper][m]:.1f}" if m in PAPER[paper] else "-"] if paper else []
        lines.append(f"| {method_labels().get(m, m)} | " + " | ".join([*cells, n_seeds, *figure]) + " |")
    if partial:
        legend += (
            '\n\nThe mean is over the seeds that have finished every task; seeds "k of n": k of the n'
            " seeds with runs so far (the task columns hold all n)."
        )
    return "\n".join(lines) + legend


def _load_runs(
    paths: Iterable[str | Path], methods: Sequence[str] | None, seeds: Sequence[int] | None = None
) -> list[RunResult]:
    """The runs of every results file under ``paths`` (only ``methods``' and ``seeds``' when given,
    each of which must have one)."""
    paths = list(paths)
    files = find_results(paths)
    if not files:
        raise FileNotFoundError(f"no eval/{RESULTS_FILE} under {', '.join(map(str, paths))}")
    runs = [load_run(f) for f in files]
    where = ", ".join(map(str, paths))
    for option, key, wanted in (("--methods", "method", methods), ("--seeds", "seed", seeds)):
        if wanted is None:
            continue
        unknown = sorted(set(wanted) - {getattr(r, key) for r in runs})
        if unknown:
            raise ValueError(f"{option} {' '.join(map(str, unknown))}: no run of it under {where}")
        runs = [r for r in runs if getattr(r, key) in wanted]
    return runs


def check_protocol(runs: Sequence[RunResult], one_run_each: bool = True) -> None:
    """Every run of one report ran the same protocol (episodes per evaluation, evaluation seed,
    test episodes and seed, every evaluation setting its provenance records, and, for finished runs,
    number of evaluated checkpoints), and (``one_run_each``) each method, seed and task has one run:
    otherwise a `ValueError` names the file and the setting that differ."""
    finished = [r for r in runs if r.finished]
    checks: list[tuple[str, Callable[[RunResult], object], Sequence[RunResult]]] = [
        ("episodes per task and evaluation", lambda r: r.episodes_per_task, runs),
        ("evaluation seed", lambda r: r.eval_seed, runs),
        ("test episodes per task", lambda r: r.test_episodes_per_task, finished),
        ("test seed", lambda r: r.test_seed, finished),
        ("evaluated checkpoints", lambda r: r.evaluations, finished),
    ]
    # `envs` names each of a run's tasks' environment: runs of other tasks differ in it by design,
    # so it is compared task by task below
    settings = sorted({k for r in runs for k in r.evaluation} - {"envs"})
    recorded = [r for r in runs if r.evaluation]  # runs from before provenance record none
    for k in settings:
        checks.append((f"evaluation setting {k!r}", lambda r, k=k: json.dumps(r.evaluation.get(k)), recorded))
    env_of: dict[str, tuple[str, Path]] = {}
    for r in recorded:
        for task, env in sorted((r.evaluation.get("envs") or {}).items()):
            first, where = env_of.setdefault(task, (env, r.path))
            if env != first:
                raise ValueError(
                    f"{r.path}: evaluation setting 'envs' runs {task} in {env!r}, but {where} in "
                    f"{first!r}; a table compares one protocol: report these folders separately"
                )
    for what, key, among in checks:
        values = Counter(key(r) for r in among)
        if len(values) > 1:
            usual = values.most_common(1)[0][0]
            odd = next(r for r in among if key(r) != usual)
            raise ValueError(
                f"{odd.path}: {what} {key(odd)}, but {values[usual]} other runs here have {usual}; "
                "a table compares one protocol: report these folders separately"
            )
    seen: dict[tuple[str, int, str], Path] = {}
    for r in runs if one_run_each else ():
        for t in r.best:
            first = seen.setdefault((r.method, r.seed, t), r.path)
            if first != r.path:
                raise ValueError(
                    f"{r.path}: a second result of {r.method}, seed {r.seed}, {t} (first: {first})"
                )


def report(
    paths: Iterable[str | Path],
    out: Path | None = None,
    paper: str | None = None,
    reps: int = BOOTSTRAP_REPS,
    methods: Sequence[str] | None = None,
    cost: bool = False,
    pretrain: Sequence[Path] = (),
    figures: FigureFiles | None = None,
    write_figures: bool = True,
    root: Path = Path("."),
    against: Sequence[str | Path] = (),
    against_labels: tuple[str, str] = DEFAULT_LABELS,
    seeds: Sequence[int] | None = None,
) -> str:
    """The markdown report of every results file under ``paths``: the per-task table, then
    rliable's aggregates (`prise.report.statistics`) when a method has finished runs on every task.

    Args:
        paths: run folders, folders of runs, or results files.
        out: write the report here, with its figures beside it (``<out>.png``: bars,
            ``<out>_intervals.png``, ``<out>_tasks.png``, and ``<out>_tokens.png`` when runs
            measured their tokens).
        paper: a benchmark of `PAPER`: add the paper's figure for each method.
        reps: bootstrap replications.
        methods: only these methods' runs (default: every method found).
        cost: add the cost table (`prise.report.cost_table`).
        pretrain: with ``cost``, folders of the pretraining runs (stage I and II seconds).
        figures: where the figures go and whom they are linked from (a docs block); the returned
            text then ends with their links. ``out`` implies `FigureFiles.beside` it, linked in the
            file written, not in the text returned (which the terminal shows).
        write_figures: write the figures' PNGs (a docs ``--check`` only compares the text).
        root: the repository root, where ``results/bench`` is looked up for the cost table.
        against: another archive of the same methods: add the paired comparison of the runs with
            it (`prise.report.paired_comparison`), under the same evaluation settings.
        against_labels: with ``against``, what the runs and that archive are.
        seeds: only these seeds' runs (default: every seed found), so that every method of a
            table is read on the same seeds where some ran more.
    """
    linked = figures is not None
    if out is not None:
        check_out_is_ours(out)
        figures = FigureFiles.beside(out)
    runs = _load_runs(paths, methods, seeds)
    others = _load_runs(against, methods, seeds) if against else []
    check_protocol(runs)
    if others:  # the two archives: each one run per cell, and together one protocol
        check_protocol(others)
        check_protocol([*runs, *others], one_run_each=False)
    text = markdown_table(runs, paper)
    unfinished = [str(r.path.parent.parent) for r in runs if not r.finished]
    if unfinished:
        text += "\n\nStill running or stopped early (their last evaluation is used): " + ", ".join(unfinished)
    episodes = sorted({r.episodes_per_task for r in runs}, key=str)
    checkpoints = sorted({r.evaluations for r in runs if r.finished})
    text += (
        f"\n\nSuccess %, {protocols_phrase(protocols_of(runs))}, mean ± std over seeds; "
        f"{len(runs)} runs ({seeds_phrase(r.seed for r in runs)}); "
        f"episodes per task and evaluation: {', '.join(map(str, episodes))}; "
        f"evaluated checkpoints per finished run: {', '.join(map(str, checkpoints)) or '-'}."
    )
    tested = [r for r in runs if r.tested]
    if protocols_of(runs) == TEST_PROTOCOLS and tested:
        text += (
            f" Best: the best of the training's evaluations, picked and scored on the same "
            f"validation episodes (seed {tested[0].eval_seed}): the paper's figure, biased upwards by the "
            f"pick. Selected: the checkpoint those evaluations picked, scored on "
            f"{tested[0].test_episodes_per_task} test episodes per task (seed {tested[0].test_seed}); "
            "final: the last checkpoint on the same test episodes."
        )
    found, _, stats = summarize(runs)
    compression = representation_table(runs, found)
    if compression:
        text += "\n\n" + compression
    if cost:
        costs = cost_table(runs, found, root, pretrain)
        text += "\n\n" + (costs or "Cost: no run here has a timing.json.")
    grid = ScoreGrid.of(runs, found)
    figure = PAPER[paper] if paper else None
    agg = aggregates(grid, reps) if grid.methods else {}
    labels = method_labels()
    poi = improvements(grid, reps=reps)
    statistics = statistics_markdown(grid, agg, poi, labels, figure, reps)
    if statistics:
        text += "\n\n" + statistics
        reading = plain_reading(poi, labels, grid.seeds, grid.protocols)
        text += "\n\n" + reading if reading else ""
        paired = paired_methods_markdown(grid, labels, reps, runs)
        text += "\n\n" + paired if paired else ""
    if others:
        text += "\n\n" + paired_markdown(runs, others, against_labels, found, labels, reps)
    if figures is not None:
        tokens = tokens_per_step(runs, grid.methods)
        kinds = ["bars", *(["intervals", "tasks"] if statistics else [])]
        kinds += ["tokens"] if statistics and tokens else []
        if write_figures:
            figures.prefix.parent.mkdir(parents=True, exist_ok=True)
            means = lambda m, p: stats[m]["mean"][p]  # noqa: E731
            bar_chart(found, means, labels, figures.path("bars"), protocols_of(runs))
            if statistics:
                interval_plot(agg, labels, figures.path("intervals"), figure)
                per_task_plot(grid, labels, figures.path("tasks"))
            if "tokens" in kinds:
                tokens_plot(tokens, agg, labels, figures.path("tokens"))
        links = "\n\n" + "\n".join(figures.link(k) for k in kinds)
        if out is not None:
            write_text_atomic(out, text + links + "\n")
        if linked:
            text += links
    return text


def tokens_per_step(runs: Sequence[RunResult], methods: Sequence[str]) -> dict[str, float]:
    """Each method's mean tokens per action step over its runs that measured it."""
    out = {}
    for m in methods:
        measured = [
            r.representation["tokens_per_step"]
            for r in runs
            if r.method == m and "tokens_per_step" in r.representation
        ]
        if measured:
            out[m] = sum(measured) / len(measured)
    return out


def representation_table(runs: Sequence[RunResult], methods: Sequence[str]) -> str:
    """Each token method's compression and reconstruction on its runs' own few-shot demos
    (results.json's ``representation``, means over runs), and, where a method plans chunks of
    tokens, how many of its rollouts' plans were malformed, as markdown; empty when no run has them."""
    labels = method_labels()
    chunked = any(_plans_chunks(r) for r in runs)
    rows = []
    for method in methods:
        measured = [r.representation for r in runs if r.method == method and r.representation]
        if not measured:
            continue
        tokens = sum(m["tokens_per_step"] for m in measured) / len(measured)
        l1 = sum(m["reconstruction_l1"] for m in measured) / len(measured)
        malformed = f" {_malformed_plans([r for r in runs if r.method == method])} |" if chunked else ""
        rows.append(
            f"| {labels.get(method, method)} | {tokens:.3f} | {l1:.4f} |{malformed} {len(measured)} |"
        )
    if not rows:
        return ""
    note = (
        " Malformed plans: of the chunks the policy planned in its rollouts (every evaluation, validation "
        "and test episodes), the share whose token sequence did not decode to a whole chunk, repaired as "
        "the representation's docstring says; summed over the runs that counted them (runs from before "
        "2026-12-25 did not: the cell says where some did not)."
    )
    return "\n".join(
        [
            "| method | tokens per step | reconstruction L1 |"
            + (" malformed plans % |" if chunked else "")
            + " runs |",
            "|---|---|---|" + ("---|" if chunked else "") + "---|",
            *rows,
            "",
            "Measured on each run's own few-shot demos, which its representation was not fitted on: tokens "
            "per action step as a rollout plays them, and the L1 per action dimension of the demo's actions "
            "decoded from their own tokens (on the demo's own states where the representation reads the "
            "state); mean over runs." + (note if chunked else ""),
        ]
    )


def _plans_chunks(run: RunResult) -> bool:
    """A run of a policy that plans chunks of tokens (it counts malformed ones on its demos)."""
    return run.plans is not None or "malformed_chunks" in run.representation


def _malformed_plans(runs: Sequence[RunResult]) -> str:
    """The share of planned chunks that were malformed, over the runs that counted them ("-" for
    a method that plans no chunks)."""
    if not any(_plans_chunks(r) for r in runs):
        return "-"
    counted = [r.plans for r in runs if r.plans is not None]
    plans, bad = sum(p for p, _ in counted), sum(b for _, b in counted)
    if not plans:
        return "not counted"
    share = f"{100 * bad / plans:.1f}"
    return share if len(counted) == len(runs) else f"{share} ({len(counted)} of {len(runs)} runs)"
