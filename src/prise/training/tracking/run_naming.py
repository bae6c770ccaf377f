"""Run names that say what ran: ``<method>-<suite>-<task set>-s<seed>``, grouped without the seed.

The run name is also the run folder's name (``runs/<experiment>/<run name>``), so a training
resumed with ``--ckpt_path last`` finds its own folder, and a new run of the same experiment
gets the next free folder (``...-s0-1``) instead of overwriting one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prise.core.benchmark import benchmark_of
from prise.core.suites import LIBERO_SUITES, METAWORLD_SUITES

STAGE1_CKPT = "prise_stage1.ckpt"  # <run>/checkpoints/: the finished stage-I checkpoint, vocabulary inside


@dataclass(frozen=True)
class RunName:
    """What identifies a run: its method, suite, task set and seed."""

    method: str
    suite: str
    tasks: str
    seed: int | None

    @property
    def group(self) -> str:
        """The experiment: every seed of it shares this group."""
        return f"{self.method}-{self.suite}-{self.tasks}"

    @property
    def name(self) -> str:
        return f"{self.group}-s{'none' if self.seed is None else self.seed}"


def task_set_label(tasks: Sequence[str]) -> str:
    """A suite's name as is (``mt45``), one or two tasks by name (``hand-insert``), else a count."""
    tasks = list(tasks)
    if len(tasks) == 1 and tasks[0] in (*METAWORLD_SUITES, *LIBERO_SUITES):
        return tasks[0]
    if len(tasks) <= 2:
        return "+".join(t.removesuffix("-v3") for t in tasks)
    return f"{len(tasks)}tasks"


def suite_of(env_args: Sequence[Mapping[str, Any]], data_dir: str | Path) -> str:
    """The benchmark the demo files were recorded in (`benchmark_of` their ``env_args``; files
    of several benchmarks join their names with ``+``), else the data folder's name."""
    benchmarks = sorted({benchmark_of(a) for a in env_args})
    return "+".join(benchmarks) if benchmarks else Path(data_dir).name


# What a run writes before its first training step; a folder holding only these is a run that
# failed at its start, and the next run of that name takes it over instead of becoming `-1`.
STUB_FILES = {"config.yaml", "wandb_id", "wandb", "hparams.yaml"}


def is_stub(folder: Path) -> bool:
    """A folder that exists but holds nothing a finished step wrote (no metrics, no checkpoint)."""
    return folder.is_dir() and all(p.name in STUB_FILES for p in folder.iterdir())


def run_folder(root: Path, name: str, resume: bool) -> Path:
    """``root/name`` or, when taken, the next free ``root/name-N``; with ``resume``, the newest
    existing one (the run a ``--ckpt_path last`` continues). The newest folder is reused when it
    is a stub of a run that failed before its first step."""
    taken = [root / name] if (root / name).exists() else []
    n = 1
    while (root / f"{name}-{n}").exists():
        taken.append(root / f"{name}-{n}")
        n += 1
    if taken and (resume or is_stub(taken[-1])):
        return taken[-1]
    return root / name if not taken else root / f"{name}-{n}"
