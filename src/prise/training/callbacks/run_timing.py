"""`RunTiming`: a run's wall time by phase, written to ``<run>/timing.json`` when fit ends.

Every `prise fit` run gets it (like its checkpoint callback). The phases, in seconds, add up to
the process's wall time until the file is written:

    start-up          imports, config, building the module and loggers (the clock starts when
                      `prise` starts)
    data/load         reading the demo files (DemoDataModule.setup)
    fit start         moving to the device, other setup hooks
    data/relabel      a skill policy's relabelling of its demos (once per run)
    training steps    the training loop, less what follows
    validation        the validation loops (a pretraining's validation split)
    eval/...          per evaluation: env construction, simulation (waiting on the workers),
                      policy (the agent's forward passes), video (GIFs), other (results, plots)
    checkpoints       writing checkpoint files
    stage II          building the vocabulary (BPE), at a pretraining's end
    teardown          after training: closing the environments, the loggers

with what was counted (``train_steps``, ``env_steps``, ``evaluations``, ``checkpoints``) and the
torch threads it ran with (``threads``: they decide a CPU run's float rounding). Each
process that runs the run is one segment, and the file's ``total`` sums them. The segment is also
written at every checkpoint (``"ended": "checkpoint"``), so a process killed midway (a session's
end, a preempted job) leaves its time up to its last checkpoint, the point its resumed run goes on
from; without that, a resumed run's cost would read as its last segment's alone. results.json
stays as it was (its bytes do not depend on timing), so a rerun on the same machine gives the same
results.json.
"""

from __future__ import annotations

import json
from typing import Any

import lightning.pytorch as pl
import torch

from prise.core.atomic_write import write_text_atomic
from prise.core.phase_clock import RUN_CLOCK, TIMING_FILE, read_segments, segment, timing_file
from prise.training.callbacks.run_folder import run_dir


class RunTiming(pl.Callback):
    """Marks the moments fit passes and writes ``timing.json`` (rank 0) at each checkpoint and at
    its teardown."""

    def __init__(self) -> None:
        self._first_step: int | None = None
        self._earlier: list[dict[str, Any]] | None = None  # the segments of earlier processes
        self._fitting = False  # a checkpoint outside fit (a user's save_checkpoint) is not timed

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if stage != "fit":
            return
        if "fit_setup" in RUN_CLOCK.marks:  # an earlier fit in this process (a notebook, tests)
            RUN_CLOCK.reset()  # this one's start-up and data load are then not known
        # nothing before setup steps an env or trains: counts so far are other work of this
        # process (a `prise eval`-like call in a notebook or a test), not this run's
        RUN_CLOCK.counts.clear()
        RUN_CLOCK.mark("fit_setup")
        self._first_step, self._earlier, self._fitting = None, None, True

    def on_train_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.mark("train_start")
        self._first_step = trainer.global_step

    def on_validation_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.begin("validation")

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.end("validation")

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.mark("train_end")

    def on_save_checkpoint(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if self._fitting:
            self._write(trainer, ended="checkpoint")

    def teardown(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if stage == "fit":
            self._write(trainer, ended="end")
            self._fitting = False

    def _write(self, trainer: pl.Trainer, ended: str) -> None:
        """This process's segment so far after the earlier processes' ones (read once, before this
        process first writes: its own later writes replace its segment, never add one)."""
        if trainer.fast_dev_run or not trainer.is_global_zero:
            return
        path = run_dir(trainer) / TIMING_FILE
        if self._earlier is None:
            self._earlier = read_segments(path)
        start = self._first_step if self._first_step is not None else trainer.global_step
        # the thread count decides a CPU run's float rounding: seed 0's stage I at 1 and at 2
        # threads are two models (2026-12-18), so each segment records the count it ran with
        now = segment(RUN_CLOCK, trainer.global_step - start, ended=ended) | {
            "threads": torch.get_num_threads()
        }
        write_text_atomic(path, json.dumps(timing_file([*self._earlier, now]), indent=1))
