"""Choosing a setting without the held-out tasks: `prise-study cpu --choose act_chunk`.

A setting the paper tuned (ACT's chunk size k in {3, 5, 8, 10, 15}) must not be picked by the
held-out tasks' success. A choice trains the method on a few *pretraining* tasks in the few-shot
shape (5 demos each) and compares a validation number on 20 other demos of the same tasks; the
value with the lowest mean wins. No rollouts, no held-out task is touched.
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
    """

    ablation: Ablation
    metric: str
    tasks: tuple[str, ...]
    train_demos: int = 5
    val_demos: int = 20
    steps: int = 2000
    why: str = ""

    def overrides(self) -> list[str]:
        """What turns the method's few-shot config into a validation-only run of this shape."""
        demos = self.train_demos + self.val_demos
        return [
            f"--data.init_args.max_demos_per_task={demos}",
            f"--data.init_args.val_fraction={self.val_demos / demos}",
            f"--trainer.max_steps={self.steps}",
            f"--trainer.val_check_interval={self.steps // 4}",
            "--trainer.check_val_every_n_epoch=null",  # val_check_interval then counts global steps
            f"--checkpoint.every_n_train_steps={self.steps}",
            "--trainer.callbacks=[]",  # no rollouts
        ]


CHOICES: dict[str, Choice] = {
    "act_chunk": Choice(
        ABLATIONS["act_chunk"],
        metric="val/first_action_l1",
        tasks=("peg-insert-side-v3", "assembly-v3"),  # pretraining tasks nearest the held-out five
        why="L1 of the test-time (s = 0) chunk's first action: unlike the chunk loss it does not grow with k",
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
    name = choice.ablation.name
    head = " | ".join(t.removesuffix("-v3") for t in choice.tasks)
    lines = [
        f"Choice of `{name}` ({choice.ablation.about}) on pretraining tasks, never the held-out ones: "
        f"{choice.train_demos} demos of each, {choice.steps} steps, `{choice.metric}` on "
        f"{choice.val_demos} other demos of the same task (lower is better). {choice.why}.",
        "",
        f"| {name} | {head} | mean |",
        "|---" * (len(choice.tasks) + 2) + "|",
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
    return "\n".join(lines), chosen
