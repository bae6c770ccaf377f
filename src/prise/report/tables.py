"""The report of a study: the per-task table (best / final checkpoint, or best / selected / final
on test episodes, mean ± std over seeds),
rliable's statistics and the figures, from runs' ``eval/results.json`` files. `prise-report`
(`prise.cli.report`) is its command line; its help says what each part means."""

from __future__ import annotations

import contextlib
import json
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from prise.core.atomic_write import write_text_atomic
from prise.eval.results import RESULTS_FILE
from prise.experiments.methods import method_labels
from prise.report.figures import bar_chart, interval_plot, per_task_plot
from prise.report.runs import (
    TEST_PROTOCOLS,
    RunResult,
    find_results,
    load_run,
    protocols_of,
    protocols_phrase,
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
    ``protocols`` (default: `protocols_of` the runs)."""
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
    for (method, _), protos in per_seed.items():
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
        cells = [" / ".join(seed_cell(stats[m][t][p]) for p in protocols) for t in [*tasks, "mean"]]
        cells[-1] = f"**{cells[-1]}**"
        ran = {t for r in runs if r.method == m for t in r.best}
        if tasks and len(ran) < len(tasks):  # a mean over fewer tasks is not comparable: say so
            cells[-1] += f" ({len(ran)} of {len(tasks)} tasks)"
        figure = [f"{PAPER[paper][m]:.1f}" if m in PAPER[paper] else "-"] if paper else []
        lines.append(
            f"| {method_labels().get(m, m)} | " + " | ".join([*cells, str(len(seeds[m])), *figure]) + " |"
        )
    return "\n".join(lines) + legend


def check_protocol(runs: Sequence[RunResult]) -> None:
    """Every run of one report ran the same protocol (episodes per evaluation, evaluation seed,
    test episodes and seed, every evaluation setting its provenance records, and, for finished runs,
    number of evaluated checkpoints), and each method, seed and task has one run: otherwise a
    `ValueError` names the file and the setting that differ."""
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
    is no report yet, an existing file of a figure's name that the report does not link. A report
    of ours is remade in place, with the figures it links."""
    if out.is_dir():
        raise ValueError(
            f"--out {out}: is a folder; give the markdown file to write, e.g. {out / 'report.md'}"
        )
    text = ""
    if out.exists():
        with contextlib.suppress(OSError, UnicodeDecodeError):  # unreadable: not a report of ours
            text = out.read_text(encoding="utf-8")
        if _image_link(_figure_paths(out)[0]) not in text:
            raise ValueError(
                f"--out {out}: exists and is not a prise-report report; refusing to overwrite it "
                "(choose another --out, or move it away)"
            )
    # a figure of ours is one the report there links; any other file of a figure's name is someone's
    taken = [str(f) for f in _figure_paths(out) if f.exists() and _image_link(f) not in text]
    if taken:
        raise ValueError(
            f"--out {out}: its figures would overwrite {', '.join(taken)}, which no report links; "
            "choose another --out, or move them away"
        )


def report(
    paths: Iterable[str | Path], out: Path | None = None, paper: str | None = None, reps: int = BOOTSTRAP_REPS
) -> str:
    """The markdown report of every results file under ``paths``: the per-task table, then
    rliable's aggregates (`prise.report.statistics`) when a method has finished runs on every task.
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
        f"\n\nSuccess %, {protocols_phrase(protocols_of(runs))}, mean ± std over seeds; "
        f"{len(runs)} runs, episodes per task and evaluation: {', '.join(map(str, episodes))}; "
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
    methods, _, stats = summarize(runs)
    compression = representation_table(runs, methods)
    if compression:
        text += "\n\n" + compression
    grid = ScoreGrid.of(runs, methods)
    figure = PAPER[paper] if paper else None
    agg = aggregates(grid, reps) if grid.methods else {}
    labels = method_labels()
    statistics = statistics_markdown(grid, agg, improvements(grid, reps=reps), labels, figure, reps)
    if statistics:
        text += "\n\n" + statistics
    if out is not None:
        bars, intervals, tasks = _figure_paths(out)
        figures = [bar_chart(methods, lambda m, p: stats[m]["mean"][p], labels, bars, protocols_of(runs))]
        if statistics:
            figures.append(interval_plot(agg, labels, intervals, figure))
            figures.append(per_task_plot(grid, labels, tasks))
        images = "\n".join(map(_image_link, figures))
        write_text_atomic(out, text + f"\n\n{images}\n")
    return text


def representation_table(runs: Sequence[RunResult], methods: Sequence[str]) -> str:
    """Each token method's compression and reconstruction on its runs' own few-shot demos
    (results.json's ``representation``, means over runs), as markdown; empty when no run has them."""
    labels = method_labels()
    rows = []
    for method in methods:
        measured = [r.representation for r in runs if r.method == method and r.representation]
        if not measured:
            continue
        tokens = sum(m["tokens_per_step"] for m in measured) / len(measured)
        l1 = sum(m["reconstruction_l1"] for m in measured) / len(measured)
        chunks = sum(m.get("chunks", 0) for m in measured)
        bad = sum(m.get("malformed_chunks", 0) for m in measured)
        malformed = f"{100 * bad / chunks:.1f}" if chunks else "-"
        rows.append(
            f"| {labels.get(method, method)} | {tokens:.3f} | {l1:.4f} | {malformed} | {len(measured)} |"
        )
    if not rows:
        return ""
    return "\n".join(
        [
            "| method | tokens per step | reconstruction L1 | malformed chunks % | runs |",
            "|---|---|---|---|---|",
            *rows,
            "",
            "Measured on each run's own few-shot demos, which its representation was not fitted on: tokens "
            "per action step as a rollout plays them, and the L1 per action dimension of the demo's actions "
            "decoded from their own tokens (on the demo's own states where the representation reads the "
            "state); mean over runs.",
        ]
    )
