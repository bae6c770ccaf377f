"""The stage-I budget, read off the pretraining tasks' validation curve (never held-out success).

The paper trains stage I for 200,100 steps of 512 windows on GPUs; a CPU cannot. The CPU budget
is set by a rule fixed before its curve was seen (issue 32): within the ~45-minute cap of one
pretraining on 2 cores, train the number of epochs whose validation loss (Eq. 4 on the 5% of
MT45 demos held out of training) is lowest on seed 0. Every seed's curve is tabled, so a reader
sees whether the loss was still falling at the cap.

The study writes the table after its pretrainings (``choices/stage1_epochs.md``) from each run's
``metrics.csv``; the archive keeps those files, so the table regenerates from results/.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from prise.core.phase_clock import TIMING_FILE

CURVE_METRICS = ("val/loss", "val/loss_act_decode", "val/loss_dyn")


def validation_curve(folder: Path) -> dict[int, dict[str, float]]:
    """``{epoch (1-based): {metric: value}}`` of a pretraining's per-epoch validations."""
    path = folder / "metrics.csv"
    if not path.is_file():
        return {}
    curve: dict[int, dict[str, float]] = {}
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            if row.get("val/loss") and row.get("epoch"):
                epoch = int(float(row["epoch"])) + 1
                curve[epoch] = {m: float(row[m]) for m in CURVE_METRICS if row.get(m)}
    return curve


def last_step(folder: Path) -> int | None:
    """The last step a run's ``metrics.csv`` logged (stage II's row, at the final global step of
    a pretraining), or ``None`` where it has none."""
    try:
        with (folder / "metrics.csv").open(newline="") as f:
            return max((int(float(r["step"])) for r in csv.DictReader(f) if r.get("step")), default=None)
    except (OSError, ValueError, KeyError):
        return None


def wall_cell(folder: Path) -> str:
    """A pretraining's wall minutes from its timing.json, marked where the timing covers only
    part of its steps (a run killed and resumed before timing.json was written at checkpoints
    kept only its resumed segment)."""
    try:
        total = json.loads((folder / TIMING_FILE).read_text())["total"]
        wall, timed = float(total["wall"]) / 60, int(total.get("counts", {}).get("train_steps", 0))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return "-"
    last = last_step(folder)
    if last and timed and timed < 0.99 * last:
        return f"{wall:.1f} (timed: {timed:,} of {last:,} steps)"
    return f"{wall:.1f}"


def stage1_curve_table(folders: dict[int, Path]) -> tuple[str, int | None]:
    """The validation curve of each seed's pretraining (``{seed: run folder}``) and the epochs
    the rule chooses: seed 0's lowest ``val/loss`` (the lowest seed given, if 0 is absent);
    ``None`` when no pretraining validated (a scale without validation demos)."""
    curves = {seed: validation_curve(f) for seed, f in sorted(folders.items())}
    curves = {s: c for s, c in curves.items() if c}
    if not curves:
        return "No pretraining logged a validation loss (`val/loss`): no stage-I curve.", None
    first = min(curves)
    chosen = min(curves[first], key=lambda e: curves[first][e]["val/loss"])
    epochs = sorted({e for c in curves.values() for e in c})
    lines = [
        "Stage I's validation loss (Eq. 4; `loss_act_decode`, the L1 of the decoded actions, in "
        "brackets) after each epoch on the MT45 demos held out of training. The budget is the "
        f"epoch of seed {first}'s lowest validation loss, within the ~45-minute cap of one pretraining. "
        "Wall: the run's timing.json, as it ran (alone or beside another run); a run killed and "
        "resumed before the timing was written at checkpoints has only its resumed part timed.",
        "",
        "| seed | " + " | ".join(f"epoch {e}" for e in epochs) + " | lowest at | wall (min) |",
        "|---" * (len(epochs) + 3) + "|",
    ]
    for seed, curve in curves.items():
        cells = [
            f"{curve[e]['val/loss']:.4f} ({curve[e].get('val/loss_act_decode', float('nan')):.4f})"
            if e in curve
            else "-"
            for e in epochs
        ]
        best = min(curve, key=lambda e: curve[e]["val/loss"])
        lines.append(f"| {seed} | " + " | ".join(cells) + f" | {best} | {wall_cell(folders[seed])} |")
    lines += ["", f"Chosen: **{chosen} epochs** (seed {first}'s lowest validation loss)."]
    return "\n".join(lines), chosen
