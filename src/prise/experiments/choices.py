"""Choosing a setting without the held-out tasks: `prise-study cpu --choose act_chunk`.

A setting the paper tuned (ACT's chunk size k in {3, 5, 8, 10, 15}) or did not fix for CPU (the
few-shot step budget and learning rate; the token decoder of the chunk representations,
`prise-study cpu_representations --choose token_decoder`) must not be picked by the held-out tasks' success. A
choice trains the method(s) on a few *pretraining* tasks in the few-shot shape (5 demos each) and
compares a validation number on 20 other demos of the same tasks: the value with the lowest mean
wins, or for a budget, the (value, step) with the lowest mean over the validation curve. No
rollouts, no held-out task is touched.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from prise.experiments.ablations import ABLATIONS, Ablation


@dataclass(frozen=True)
class Choice:
    """How one setting is chosen.

    Attributes:
        ablation: the `Ablation` whose values are compared (its few-shot overrides apply).
        metric: the validation column of ``metrics.csv`` compared (lower is better).
        tasks: pretraining tasks trained and validated on (never held-out ones).
        train_demos: demos trained on per task (the few-shot shape).
        val_demos: other demos of the same task validated on.
        steps: training steps per run.
        why: one line on why the metric is the right one, for the table.
        methods: the methods trained (`Method.name`s); empty: the ablation's own method.
        val_every: training steps between validations (0: four per run).
        curve: choose over the whole validation curve: the (value, step) whose metric, each
            (method, task) divided by its own lowest, has the lowest mean. The step is then the
            budget; without ``curve`` the value's last validation is compared.
        save_every: training steps between checkpoints a killed run resumes from (0: only at
            the end, ``steps``).
    """

    ablation: Ablation
    metric: str
    tasks: tuple[str, ...]
    train_demos: int = 5
    val_demos: int = 20
    steps: int = 2000
    why: str = ""
    methods: tuple[str, ...] = ()
    val_every: int = 0
    curve: bool = False
    save_every: int = 0

    @property
    def method_names(self) -> tuple[str, ...]:
        """The methods this choice trains."""
        return self.methods or (self.ablation.method,)

    def overrides(self) -> list[str]:
        """What turns the method's few-shot config into a validation-only run of this shape."""
        demos = self.train_demos + self.val_demos
        return [
            f"--data.init_args.max_demos_per_task={demos}",
            f"--data.init_args.val_fraction={self.val_demos / demos}",
            f"--trainer.max_steps={self.steps}",
            f"--trainer.val_check_interval={self.val_every or self.steps // 4}",
            "--trainer.check_val_every_n_epoch=null",  # val_check_interval then counts global steps
            f"--checkpoint.every_n_train_steps={self.save_every or self.steps}",
            "--trainer.callbacks=[]",  # no rollouts
        ]


CHOICES: dict[str, Choice] = {
    "act_chunk": Choice(
        ABLATIONS["act_chunk"],
        metric="val/first_action_l1",
        tasks=("peg-insert-side-v3", "assembly-v3"),  # pretraining tasks nearest the held-out five
        steps=10_000,  # the study's few-shot budget (the fewshot_budget choice; was 2,000)
        why="L1 of the test-time (s = 0) chunk's first action: unlike the chunk loss it does not grow with k",
    ),
    "token_decoder": Choice(
        ABLATIONS["token_decoder"],
        metric="val/chunk_l1",
        tasks=("peg-insert-side-v3", "assembly-v3"),
        steps=10_000,
        methods=("fast", "bins"),
        save_every=2_500,  # a FAST run takes about an hour here: a killed one resumes
        why=(
            "L1 per action dimension of the greedy plan's H actions, which the chunk plays open loop,"
            " on the steps inside the episode. Chosen on FAST and bins, the long sequences (up to 20"
            " and 32 tokens per chunk) where the decoder's size decides the cost; every chunk"
            " representation then uses it, so the rows differ only by their tokens"
        ),
    ),
    "fewshot_budget": Choice(
        ABLATIONS["fewshot_lr"],
        metric="val/first_action_l1",
        tasks=("peg-insert-side-v3", "assembly-v3"),
        steps=10_000,
        val_every=1_000,
        methods=("prise", "bc_pretrained"),
        curve=True,
        why=(
            "L1 of the action a rollout plays at step t (PRISE: psi of the chosen token's first code),"
            " the same number for both methods; each (method, task) is divided by its own lowest so"
            " neither method's scale dominates. 10,000 steps bounds what the study can afford here"
        ),
    ),
}


def last_value(folder: Path, metric: str) -> tuple[int, float] | None:
    """``(step, value)`` of the last logged ``metric`` in ``folder/metrics.csv``, or None."""
    path = folder / "metrics.csv"
    if not path.is_file():
        return None
    last = None
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            if row.get(metric):
                last = (int(row["step"]), float(row[metric]))
    return last


def choice_finished(folder: Path, metric: str, steps: int) -> bool:
    """The run logged ``metric`` after its last training step (of ``steps``)."""
    last = last_value(folder, metric)
    return last is not None and last[0] >= steps - 1


def choice_table(choice: Choice, rows: dict[str, list[Path]]) -> tuple[str, str]:
    """The table (per task and mean, one row per value) and the chosen value."""
    if choice.curve:
        return curve_table(choice, rows)
    name = choice.ablation.name
    tasks = [t.removesuffix("-v3") for t in choice.tasks]
    # a row's runs are seed-major, then method, then task (`PlanBuilder.choice`)
    columns = (
        tasks if len(choice.method_names) == 1 else [f"{m} {t}" for m in choice.method_names for t in tasks]
    )
    first = next(iter(rows.values()), [])
    if len(first) != len(columns):  # several seeds: name each run
        columns = [Path(f).name for f in first]
    head = " | ".join(columns)
    lines = [
        f"Choice of `{name}` ({choice.ablation.about}) on pretraining tasks, never the held-out ones: "
        f"{choice.train_demos} demos of each, {choice.steps} steps, `{choice.metric}` on "
        f"{choice.val_demos} other demos of the same task (lower is better). {choice.why}.",
        "",
        f"| {name} | {head} | mean |",
        "|---" * (len(columns) + 2) + "|",
    ]
    means: dict[str, float] = {}
    for value, folders in rows.items():
        got = [last_value(f, choice.metric) for f in folders]
        done = [g is not None and g[0] >= choice.steps - 1 for g in got]
        if all(done) and got:
            means[value] = sum(g[1] for g in got if g is not None) / len(got)
        # a run still training shows its last value and step, and leaves its row out of the choice
        cells = [
            ("-" if g is None else f"{g[1]:.4f}" if d else f"({g[1]:.4f} at step {g[0]})")
            for g, d in zip(got, done, strict=True)
        ]
        lines.append(
            f"| {value} | {' | '.join(cells)} | {f'{means[value]:.4f}' if value in means else '-'} |"
        )
    if not means:
        raise ValueError(f"no run of the {name} choice logged {choice.metric}")
    chosen = min(means, key=means.__getitem__)
    lines += ["", f"Chosen: **{name} = {chosen}** (lowest mean {choice.metric})."]
    lines += mean_curve_lines(choice, {v: rows[v] for v in means})
    return "\n".join(lines), chosen


def mean_curve_lines(choice: Choice, rows: dict[str, list[Path]]) -> list[str]:
    """Each finished value's mean metric over its runs at every validation step (the choice
    reads only the last): whether a value was still improving, or past its best, at the budget."""
    curves = {v: [metric_curve(f, choice.metric) for f in folders] for v, folders in rows.items()}
    steps = sorted(set.intersection(*(set(c) for cs in curves.values() for c in cs)))
    if len(steps) < 2:
        return []
    name = choice.ablation.name
    lines = [
        "",
        f"Mean `{choice.metric}` over the runs at each validation step (the choice reads the last):",
        "",
        f"| {name} \\ steps | " + " | ".join(f"{s:,}" for s in steps) + " |",
        "|---" * (len(steps) + 1) + "|",
    ]
    for v, cs in curves.items():
        lines.append(f"| {v} | " + " | ".join(f"{sum(c[s] for c in cs) / len(cs):.4f}" for s in steps) + " |")
    return lines


def metric_curve(folder: Path, metric: str) -> dict[int, float]:
    """Every logged ``metric`` of ``folder/metrics.csv`` by training steps done (``step + 1``)."""
    path = folder / "metrics.csv"
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        return {int(row["step"]) + 1: float(row[metric]) for row in csv.DictReader(f) if row.get(metric)}


def curve_table(choice: Choice, rows: dict[str, list[Path]]) -> tuple[str, str]:
    """The normalized validation curve of each value (one row per value, one column per
    validation step) and the chosen ``"value@steps"``. Only finished runs count."""
    name = choice.ablation.name
    curves = {v: [metric_curve(f, choice.metric) for f in folders] for v, folders in rows.items()}
    done = {v: all(c and max(c) >= choice.steps for c in cs) and bool(cs) for v, cs in curves.items()}
    finished = [v for v in rows if done[v]]
    if not finished:
        raise ValueError(f"no value of the {name} choice has finished runs logging {choice.metric}")
    groups = len(rows[finished[0]])
    if any(len(rows[v]) != groups for v in finished):
        raise ValueError(f"the {name} choice's values have different numbers of runs")
    # each (method, task) is divided by its own lowest over every finished value and step
    lowest = [min(x for v in finished for x in curves[v][i].values()) for i in range(groups)]
    steps = sorted(set.intersection(*(set(c) for v in finished for c in curves[v])))
    score = {
        (v, s): sum(curves[v][i][s] / lowest[i] for i in range(groups)) / groups
        for v in finished
        for s in steps
    }
    chosen_value, chosen_steps = min(score, key=score.__getitem__)
    labels = [f.name for f in rows[finished[0]]]
    lines = [
        f"Choice of `{name}` ({choice.ablation.about}) and the step budget on pretraining tasks, never "
        f"the held-out ones: {', '.join(choice.method_names)} on {choice.train_demos} demos of each of "
        f"{', '.join(t.removesuffix('-v3') for t in choice.tasks)}, `{choice.metric}` on "
        f"{choice.val_demos} other demos of the same task every {choice.val_every or choice.steps // 4} "
        f"steps. Each cell is the mean over the {groups} runs of the metric divided by that run's "
        f"lowest (1.000 = every run at its best; lower is better). {choice.why}.",
        "",
        f"| {name} \\ steps | " + " | ".join(f"{s:,}" for s in steps) + " |",
        "|---" * (len(steps) + 1) + "|",
    ]
    for v in rows:
        if v in finished:
            lines.append(f"| {v} | " + " | ".join(f"{score[(v, s)]:.3f}" for s in steps) + " |")
        else:
            lines.append(f"| {v} | " + " | ".join("-" for _ in steps) + " | (not finished)")
    lines += [
        "",
        f"| run | lowest `{choice.metric}` | at ({name}, steps) |",
        "|---|---|---|",
    ]
    for i, label in enumerate(labels):
        at = min(((v, s) for v in finished for s in curves[v][i]), key=lambda vs: curves[vs[0]][i][vs[1]])
        lines.append(f"| {label} | {lowest[i]:.4f} | {at[0]}, {at[1]:,} |")
    chosen = f"{chosen_value}@{chosen_steps}"
    lines += [
        "",
        f"Chosen: **{name} = {chosen_value}, {chosen_steps:,} steps** (lowest mean normalized score).",
    ]
    return "\n".join(lines), chosen
