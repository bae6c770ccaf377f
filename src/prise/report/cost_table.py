"""What each method costs, from its runs' own ``timing.json`` (`prise.core.phase_clock`): the
representation's fit, training steps per second and rollout steps per second, the last against
the bare environments (issue 33's cost figures).

- **fit**: seconds to fit the action representation on the pretraining demos (results.json's
  ``representation.fit_s``, measured inside each run). PRISE's codes are stage I's and its
  vocabulary stage II's, made once per seed for all five tasks: with ``pretrain`` folders their
  medians are read from the pretraining runs' timing.json.
- **train steps/s**: training steps over the seconds of the training window that nothing else
  measured (evaluations, checkpoints and validation are their own phases).
- **rollout steps/s**: environment steps over every ``eval/*`` phase (building the pool,
  simulation, the policy, videos).
- **vs bare**: rollout steps/s over the bare stepping rate `bench/study.py` measured (random
  actions through the same pool), read from the newest ``results/bench/study-*.json``.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Collection, Sequence
from pathlib import Path

import yaml

from prise.core.phase_clock import TIMING_FILE
from prise.experiments.methods import method_labels
from prise.experiments.settings import SETTINGS_FILE
from prise.report.bench_rates import bare_rates
from prise.report.runs import RunResult, run_timing

EVAL_PREFIX = "eval/"


def train_steps_per_s(timing: dict) -> float | None:
    """Training steps per second of the training window's own time; ``None`` without it."""
    seconds = timing.get("phases", {}).get("training steps", 0)
    steps = timing.get("counts", {}).get("train_steps", 0)
    return steps / seconds if seconds > 0 and steps else None


def rollout_steps_per_s(timing: dict) -> float | None:
    """Environment steps per second of every evaluation phase; ``None`` without rollouts."""
    seconds = sum(v for k, v in timing.get("phases", {}).items() if k.startswith(EVAL_PREFIX))
    steps = timing.get("counts", {}).get("env_steps", 0)
    return steps / seconds if seconds > 0 and steps else None


def _median(values: Sequence[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def _cell(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:,.{digits}f}"


def pretraining_seconds(
    pretrain: Sequence[Path], seeds: Collection[int] | None = None
) -> tuple[float | None, float | None, int]:
    """Median seconds of stage I (the run's wall time less stage II) and of stage II over the
    pretraining runs in ``pretrain`` (folders holding run folders), only those of ``seeds`` where
    a run says its seed (the report's runs' own stage Is), and how many were timed."""
    stage1, stage2 = [], []
    for folder in pretrain:
        for timing_file in sorted(Path(folder).glob(f"*/{TIMING_FILE}")):
            timing = run_timing(timing_file.parent)
            seed = _training_seed(timing_file.parent)
            if not timing or (seeds is not None and seed is not None and seed not in seeds):
                continue
            bpe = float(timing.get("phases", {}).get("stage II", 0.0))
            stage1.append(float(timing["wall"]) - bpe)
            stage2.append(bpe)
    return _median(stage1), _median(stage2), len(stage1)


def _training_seed(run: Path) -> int | None:
    """The seed a run folder trained with (``seed_everything`` of its study_settings.json or its
    config.yaml), or ``None`` where neither says."""
    for name, read in ((SETTINGS_FILE, json.loads), ("config.yaml", yaml.safe_load)):
        try:
            seed = read((run / name).read_text()).get("seed_everything")
        except (OSError, ValueError, AttributeError, yaml.YAMLError):
            continue
        if isinstance(seed, int) and not isinstance(seed, bool):
            return seed
    return None


def cost_table(
    runs: Sequence[RunResult], methods: Sequence[str], root: Path, pretrain: Sequence[Path] = ()
) -> str:
    """Markdown: per method, the median fit seconds, training and rollout steps per second and
    rollout against bare over its timed runs; empty when no run has a ``timing.json``."""
    labels = method_labels()
    bench = bare_rates(root)
    bare = statistics.median(env for env, _ in bench[1].values()) if bench and bench[1] else None
    stage1, stage2, pretrained = pretraining_seconds(pretrain, {r.seed for r in runs})
    rows = []
    for method in methods:
        timed = [r for r in runs if r.method == method and r.timing]
        if not timed:
            continue
        fit = _median([r.representation.get("fit_s") for r in timed])
        if fit is None and method == "prise" and stage2 is not None:
            fit_cell = f"{stage2:,.0f} (stage II)"
        elif fit is None and method == "prise_nobpe" and stage1 is not None:
            fit_cell = "0 (stage I's codes)"
        else:
            fit_cell = _cell(fit, 0)
        rollout = _median([rollout_steps_per_s(r.timing) for r in timed])
        ratio = None if rollout is None or bare is None else rollout / bare
        training = _median([train_steps_per_s(r.timing) for r in timed])
        rows.append(
            f"| {labels.get(method, method)} | {fit_cell} | {_cell(training, 1)} "
            f"| {_cell(rollout, 0)} | {_cell(ratio, 2)} | {len(timed)} |"
        )
    if not rows:
        return ""
    notes = [
        "Medians over the timed runs. Fit: seconds to fit the action representation on the pretraining "
        "demos, inside each run; training steps/s: the training window's own time (evaluations, "
        "checkpoints and validation excluded); rollout steps/s: environment steps over every evaluation "
        "phase (pool, simulation, policy, videos)."
    ]
    if stage1 is not None:
        notes.append(
            f"Stage I, the encoder every row acts on (and PRISE's codes), took a median of "
            f"{stage1 / 60:.0f} min per seed ({pretrained} pretraining runs), not counted as any row's fit."
        )
    if bench is not None and bare is not None:
        notes.append(
            f"vs bare: over the bare stepping rate of the same pool with random actions, {bare:.0f} "
            f"steps/s, measured by `bench/study.py` ({bench[0].relative_to(root).as_posix()}) on one task "
            "with one run at a time: an estimate, the same for every row."
        )
    return "\n".join(
        [
            "| method | fit (s) | train steps/s | rollout steps/s | vs bare | runs |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            " ".join(notes),
        ]
    )
