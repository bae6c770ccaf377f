"""A stand-in for `prise fit` in the study's tests (the plan's ``fit`` command): it writes a run's
final files into the folder the study names (``PRISE_STUDY_FOLDER``) at once, records each call
in ``FAKE_FIT_RECORD`` (one JSON line, with the threads Snakemake gave it), and with
``FAKE_FIT_SECONDS`` it first sleeps, holding a ``last.ckpt`` as a real run would, so that a test
can kill it halfway; the run named ``FAKE_FIT_FAIL`` fails, leaving no results."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from prise.core.phase_clock import TIMING_FILE, add_segment
from prise.eval.results import Evaluation, ResultsFile, TaskResult


def main(args: list[str]) -> int:
    folder = Path(os.environ["PRISE_STUDY_FOLDER"])
    opts = dict(a.removeprefix("--").split("=", 1) for a in args if a.startswith("--") and "=" in a)
    pretraining = folder.parent.name == "pretrain"
    with Path(os.environ["FAKE_FIT_RECORD"]).open("a") as record:
        record.write(
            json.dumps(
                {
                    "run": folder.name,
                    "root": str(folder.parent),
                    "resumed": opts.get("ckpt_path") == "last",
                    "threads": os.environ.get("OMP_NUM_THREADS"),
                    "args": args,
                }
            )
            + "\n"
        )
    (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
    (folder / "checkpoints" / "last.ckpt").write_text("training")
    time.sleep(float(os.environ.get("FAKE_FIT_SECONDS", "0")))
    if folder.name == os.environ.get("FAKE_FIT_FAIL"):
        return 1
    if pretraining:
        (folder / "checkpoints" / "prise_stage1.ckpt").write_text("stage I")
        (folder / "skill_vocabulary_stats.json").write_text(json.dumps({"zeta": 0.5}))
        return 0
    task = opts["data.init_args.tasks"].strip("[]")
    seed = int(opts["seed_everything"])
    evaluation = Evaluation(0, 10, {task: TaskResult.of([(0, seed % 2 == 0, 50), (1, True, 40)])})
    ResultsFile(folder.name.split("-")[0], seed, 2, 1000, True, [evaluation]).write(
        folder / "eval" / "results.json"
    )
    # a run's wall time by phase, as RunTiming writes it (the env steps are its episodes' lengths)
    timing = {"wall": 3.0, "phases": {"training steps": 2.0, "eval/simulation": 1.0}}
    timing["counts"] = {"env_steps": 90, "train_steps": 10}
    (folder / TIMING_FILE).write_text(json.dumps(add_segment(folder / TIMING_FILE, timing)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
