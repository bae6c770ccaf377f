"""Kill an archived few-shot run's command mid-epoch, resume it, and compare with the record.

A study job killed midway (a machine gone, a session ended) is resumed from its ``last.ckpt``.
Few-shot epochs are a few batches long (hand-insert's 5 demos make 3 batches of 128), so the
checkpoint every 1,000 steps usually falls inside an epoch; before the training loader kept its
shuffle (`data/resumable_loader.py`) such a resume drew a new permutation and the run went on as
another run. This script checks the whole path on a real run: it trains the run of an archived
record (its ``config.yaml``, as `prise fit` saved it) in a scratch folder, SIGKILLs the process
group once ``last.ckpt`` holds ``--kill-step``, resumes it with ``--ckpt_path last``, and compares
with the record, which ran straight through:

- ``metrics.csv``: every row (the killed run's rows after its checkpoint are set aside in
  ``metrics.superseded.csv`` and logged again), all columns but the evaluation's wall seconds;
- ``eval/results.json``: every evaluation (validation and test episodes) and the headline figures.

Prints JSON; exits 1 when anything differs. The record must have been made by code whose training
arithmetic is the current code's (the loader's stream is unchanged: `tests/data/`).

    python bench/resumed_fewshot.py --record results/cpu/fewshot/act_pretrained-metaworld-hand-insert-s2 \\
        --data-dir /work/run/data/metaworld_state --work /tmp/resumed --kill-step 2000
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from prise.training.checkpoint_file import CheckpointFileError, load_checkpoint

IGNORED_COLUMNS = ("eval/seconds",)  # wall time: never the same twice
HEADLINES = ("best_mean_success", "selected_test_mean_success", "final_test_mean_success")


def checkpoint_state(path: Path) -> tuple[int, dict[str, Any]] | None:
    """``(global_step, training loader state)`` of the checkpoint at ``path``, or ``None`` while
    there is none (it is written atomically)."""
    try:
        ckpt = load_checkpoint(path)
    except (CheckpointFileError, FileNotFoundError):
        return None
    loaders = ckpt["loops"]["fit_loop"].get("state_dict", {}).get("combined_loader", [{}])
    return int(ckpt["global_step"]), loaders[0] if loaders else {}


def run_folder(root: Path) -> Path | None:
    """The one run folder under ``root`` (a folder holding ``checkpoints/``), if made yet."""
    found = [p.parent for p in root.rglob("checkpoints") if p.is_dir()]
    return found[0] if len(found) == 1 else None


def fit(cmd: list[str], env: dict[str, str], root: Path, kill_step: int | None) -> dict[str, Any] | None:
    """Run ``cmd`` in its own process group; with ``kill_step``, SIGKILL it once ``last.ckpt``
    holds that step or later (polled every second) and return that checkpoint's state."""
    proc = subprocess.Popen(cmd, env=env, cwd=root, start_new_session=True, stdout=subprocess.DEVNULL)
    while proc.poll() is None:
        time.sleep(1.0)
        folder = run_folder(root) if kill_step is not None else None
        state = checkpoint_state(folder / "checkpoints" / "last.ckpt") if folder else None
        if state is not None and state[0] >= kill_step:  # type: ignore[operator]
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return {"step": state[0], "loader_state": state[1]}
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed with exit code {proc.returncode}")
    return None


def metric_rows(folder: Path) -> list[dict[str, str]]:
    """The run's ``metrics.csv`` rows with the rows set aside by a resume, in step order, less
    `IGNORED_COLUMNS` and empty cells."""
    rows: list[dict[str, str]] = []
    for name in ("metrics.csv", "metrics.superseded.csv"):
        if (folder / name).is_file():
            with (folder / name).open() as f:
                for row in csv.DictReader(f):
                    rows.append({k: v for k, v in row.items() if v and k not in IGNORED_COLUMNS})
    return sorted(rows, key=lambda r: (int(r.get("step", -1)), sorted(r.items())))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--record", type=Path, required=True, help="an archived few-shot run's folder")
    parser.add_argument("--data-dir", required=True, help="the demo folder the record was trained on")
    parser.add_argument("--stage1", help="its stage-I checkpoint (default: the path its config names)")
    parser.add_argument("--work", type=Path, required=True, help="a scratch folder (must not exist)")
    parser.add_argument("--kill-step", type=int, default=2000, help="kill once last.ckpt holds this step")
    args = parser.parse_args(argv)
    if args.work.exists():
        parser.error(f"--work {args.work}: exists; name a new folder")
    config = (args.record / "config.yaml").resolve()
    cmd = [
        sys.executable,
        "-m",
        "prise.cli",
        "fit",
        "--config",
        str(config),
        f"--data.init_args.data_dir={Path(args.data_dir).resolve()}",
        "--trainer.default_root_dir=runs",
        "--trainer.enable_progress_bar=false",
    ]
    if args.stage1:
        cmd.append(f"--model.init_args.pretrained={Path(args.stage1).resolve()}")
    args.work.mkdir(parents=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    killed = fit(cmd, env, args.work, args.kill_step)
    if killed is None:
        raise SystemExit(f"the run finished before last.ckpt held step {args.kill_step}")
    fit([*cmd, "--ckpt_path", "last"], env, args.work, None)
    folder = run_folder(args.work)
    assert folder is not None
    got, want = metric_rows(folder), metric_rows(args.record)
    results = json.loads((folder / "eval" / "results.json").read_text())
    record = json.loads((args.record / "eval" / "results.json").read_text())
    differing = sum(a != b for a, b in zip(got, want, strict=False)) + abs(len(got) - len(want))
    same = {
        "metrics_rows": got == want,
        "evaluations": results["evaluations"] == record["evaluations"],
        **{k: results[k] == record[k] for k in HEADLINES},
    }
    print(
        json.dumps(
            {
                "record": str(args.record),
                "record_code": record["provenance"]["code"],
                "code": results["provenance"]["code"],
                "killed": killed,
                "mid_epoch": bool(killed["loader_state"]),
                "rows": {"run": len(got), "record": len(want), "differing": differing},
                "headlines": {k: [results[k], record[k]] for k in HEADLINES},
                "same": same,
                "reproduced": all(same.values()),
            },
            indent=1,
        )
    )
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
