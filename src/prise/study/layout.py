"""Where a study's jobs keep their work under its root: run folders (by job id), stage-I
checkpoints, and the markers Snakemake waits for."""

from __future__ import annotations

from pathlib import Path

from prise.experiments.plan import Plan
from prise.training.tracking.run_naming import STAGE1_CKPT, run_folder

MARKERS = ".study/done"
DRAIN = ".study/drain"  # `prise-study --drain`: start no new job; the next start lifts it
DRAINED = 3  # a drained study's exit status: neither done (0) nor failed (1)


def drain_file(root: Path) -> Path:
    """The file that tells a running study's jobs not to start (`prise-study --drain`)."""
    return root / DRAIN


def marker(plan: Plan, job_id: str) -> Path:
    """The file Snakemake waits for: written when the job is done."""
    return plan.root / MARKERS / f"{job_id}.done"


def folder_of(plan: Plan, job_id: str) -> Path:
    """A run's folder: the newest run folder of its id's name (``-1``, ... after a failed start)."""
    path = plan.root / job_id
    return run_folder(path.parent, path.name, resume=True)


def stage1_file(run: Path) -> Path:
    """Where a pretraining run folder keeps its finished stage I (in a root and in its archive)."""
    return run / "checkpoints" / STAGE1_CKPT


def stage1_checkpoint(plan: Plan, job_id: str) -> Path:
    """The stage-I checkpoint a pretraining or tokenize job makes, there or not."""
    job = plan[job_id]
    if job.kind == "tokenize":
        return plan.root / f"{job_id}.ckpt"
    return stage1_file(folder_of(plan, job_id))
