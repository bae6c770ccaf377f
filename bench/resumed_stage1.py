"""Retrain an archived stage I that was killed and resumed, the way it was made, and compare records.

The archived stage Is of seeds 4, 5 and 6 (``results/cpu/pretrain/``) were killed at an epoch's
checkpoint and resumed by code that did not restore the random state (up to 2a8961d; d133986 added
`RandomStateCheckpoint`), so the resumed part shuffled, dropped out and augmented from a
fresh seed. An uninterrupted retrain is therefore another model. This script makes the same model
again: it runs the study's own job for the seed (``python -m prise.study.job PLAN JOB``) with the
code given by ``--code`` (a checkout of that older commit), SIGKILLs its process group once
``last.ckpt`` holds the step the archived run resumed from (its config says ``ckpt_path: last``,
and its one timing segment counts the steps after it), runs the job again, which resumes from
``last.ckpt``, and compares the run's ``metrics.csv`` and ``skill_vocabulary_stats.json`` with
the archived record's, byte for byte. Prints JSON. Done by hand on 2026-12-18 for all three
(``results/bench/stage1-threads-s0-2026-12-18/README.md``); this is that procedure as one command.

    git worktree add /tmp/old 2a8961d
    python bench/resumed_stage1.py --seed 4 --code /tmp/old/src --root runs/metaworld_cpu

Run it before the study needs the seed's stage I, in a root whose plan names that seed (any
``prise-study cpu --seeds ... 4 5 6`` call writes it and restores the archive's records there);
the study's archive then keeps the stage I as the record's (its ``metrics.csv`` being the
record's to the byte), so no machine needs to do this again.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from prise.core.phase_clock import TIMING_FILE
from prise.experiments.stage1_budget import last_step
from prise.training.checkpoint_file import CheckpointFileError, load_checkpoint

ARCHIVE = Path("results/cpu/pretrain")
COMPARED = ("metrics.csv", "skill_vocabulary_stats.json")


def resumed_from(record: Path) -> int:
    """The step an archived resumed stage I went on from: its steps in all less those of its timing."""
    timing = json.loads((record / TIMING_FILE).read_text())
    if "ckpt_path: last" not in (record / "config.yaml").read_text():
        raise SystemExit(f"{record}: not a resumed run (its config.yaml has no `ckpt_path: last`)")
    total = last_step(record)
    if total is None:
        raise SystemExit(f"{record}: its metrics.csv logged no step")
    return total - int(timing["total"]["counts"]["train_steps"])


def checkpoint_step(path: Path) -> int | None:
    """``global_step`` of the checkpoint at ``path``, or ``None`` while there is none."""
    try:
        return int(load_checkpoint(path)["global_step"])
    except (CheckpointFileError, KeyError):  # not written yet (it is written atomically)
        return None


def run_job(plan: Path, job: str, env: dict[str, str], kill_at: int | None, folder: Path) -> int | None:
    """The study's job in its own process group; with ``kill_at``, SIGKILLed once ``last.ckpt``
    holds that step (polled every second). Returns the step it was killed at."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "prise.study.job", str(plan), job], env=env, start_new_session=True
    )
    while proc.poll() is None:
        time.sleep(1.0)
        if kill_at is None:
            continue
        step = checkpoint_step(folder / "checkpoints" / "last.ckpt") if folder.is_dir() else None
        if step is not None and step >= kill_at:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return step
    if proc.returncode != 0:
        raise SystemExit(f"{job} failed with exit code {proc.returncode}")
    return None


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seed", type=int, required=True, help="the stage I's seed (4, 5 or 6)")
    parser.add_argument("--code", required=True, help="src/ of the code that resumed it (PYTHONPATH)")
    parser.add_argument("--root", default="runs/metaworld_cpu", help="the study root (its plan.json)")
    parser.add_argument("--archive", default=str(ARCHIVE), help="the archived stage-I records")
    args = parser.parse_args(argv)
    name = f"pretrain-metaworld-mt45-s{args.seed}"
    record, root = Path(args.archive) / name, Path(args.root)
    kill_at = resumed_from(record)
    folder = root / "pretrain" / f"{name}-1"  # beside the restored record, as the study trains it
    if folder.exists():
        raise SystemExit(f"{folder} exists: move it away first (this script trains it from the start)")
    env = {**os.environ, "PYTHONPATH": str(Path(args.code).resolve()), "OMP_NUM_THREADS": "1"}
    plan, job = root / ".study" / "plan.json", f"pretrain/{name}"
    killed = run_job(plan, job, env, kill_at, folder)
    if killed != kill_at:
        raise SystemExit(f"killed at step {killed}, not {kill_at}: the checkpoint came too late")
    run_job(plan, job, env, None, folder)
    same = {n: (folder / n).read_bytes() == (record / n).read_bytes() for n in COMPARED}
    print(
        json.dumps(
            {
                "seed": args.seed,
                "killed_at": killed,
                "run": str(folder),
                "record": str(record),
                "same": same,
                "sha256": {n: sha256(folder / n) for n in COMPARED},
                "reproduced": all(same.values()),
            },
            indent=1,
        )
    )
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
