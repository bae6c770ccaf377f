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

from filelock import FileLock, Timeout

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

    @staticmethod
    def seed_in(folder: str, group: str) -> int | None:
        """The seed of a run folder of ``group`` (``<group>-s<seed>``, or ``-s<seed>-<n>`` for a
        later run of that name), or ``None`` for a folder of another group or no seed."""
        seed = folder.removeprefix(f"{group}-s").split("-")[0] if folder.startswith(f"{group}-s") else ""
        return int(seed) if seed.isdigit() else None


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
RUN_LOCK = ".run.lock"  # held by the process that trains the run (an flock: a dead one holds none)
STUB_FILES = {"config.yaml", "wandb_id", "wandb", "hparams.yaml", RUN_LOCK}
LAST_CKPT = "last.ckpt"


class RunBusyError(RuntimeError):
    """The run a ``--ckpt_path last`` would continue is being trained by another live process."""


def is_stub(folder: Path) -> bool:
    """A folder that exists but holds nothing a finished step wrote (no metrics, no checkpoint)."""
    return folder.is_dir() and all(p.name in STUB_FILES for p in folder.iterdir())


def _folders(root: Path, name: str) -> list[Path]:
    """``root/name``, ``root/name-1``, ... as far as they exist, oldest first."""
    taken = [root / name] if (root / name).exists() else []
    n = 1
    while (root / f"{name}-{n}").exists():
        taken.append(root / f"{name}-{n}")
        n += 1
    return taken


def run_folder(root: Path, name: str, resume: bool, busy: frozenset[Path] = frozenset()) -> Path:
    """``root/name`` or, when taken, the next free ``root/name-N``; with ``resume``, the newest one
    holding ``checkpoints/last.ckpt`` (the run a ``--ckpt_path last`` continues; a stub a failed
    start left after it is passed over), else the newest one. Otherwise the newest folder is
    reused when it is a stub of a run that failed before its first step and is not in ``busy``
    (folders that live runs hold)."""
    taken = _folders(root, name)
    if resume and taken:
        resumable = [f for f in taken if (f / "checkpoints" / LAST_CKPT).is_file()]
        return resumable[-1] if resumable else taken[-1]
    if taken and taken[-1] not in busy and is_stub(taken[-1]):
        return taken[-1]
    n = len(taken)
    while (root / (name if n == 0 else f"{name}-{n}")) in busy:
        n += 1
    return root / name if n == 0 else root / f"{name}-{n}"


def claim_run_folder(root: Path, name: str, resume: bool) -> tuple[Path, FileLock]:
    """`run_folder`, made and locked for this process (`RUN_LOCK`): two processes that start a run
    of one name at once get two folders, and a resume never trains into a live run. Keep the
    lock for the life of the run. Raises `RunBusyError` when the run to resume is live."""
    busy: set[Path] = set()
    while True:
        folder = run_folder(root, name, resume, frozenset(busy))
        folder.mkdir(parents=True, exist_ok=True)
        lock = FileLock(folder / RUN_LOCK)
        try:
            lock.acquire(timeout=0)
        except Timeout:
            if resume and (folder / "checkpoints" / LAST_CKPT).is_file():
                raise RunBusyError(
                    f"{folder}: another process trains this run now (it holds {folder / RUN_LOCK}); "
                    "wait for it to end before resuming it with --ckpt_path last"
                ) from None
            busy.add(folder)
            continue
        return folder, lock
