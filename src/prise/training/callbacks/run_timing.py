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

with what was counted (``train_steps``, ``env_steps``, ``evaluations``, ``checkpoints``). A
resumed run adds a segment; the file's ``total`` sums them. results.json stays as it was (its
bytes do not depend on timing), so a rerun on the same machine gives the same results.json.
"""

from __future__ import annotations

import json

import lightning.pytorch as pl

from prise.core.atomic_write import write_text_atomic
from prise.core.phase_clock import RUN_CLOCK, TIMING_FILE, add_segment, segment
from prise.training.callbacks.run_folder import run_dir


class RunTiming(pl.Callback):
    """Marks the moments fit passes and writes ``timing.json`` (rank 0) at its teardown."""

    def __init__(self) -> None:
        self._first_step: int | None = None

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if stage != "fit":
            return
        if "fit_setup" in RUN_CLOCK.marks:  # an earlier fit in this process (a notebook, tests)
            RUN_CLOCK.reset()  # this one's start-up and data load are then not known
        # nothing before setup steps an env or trains: counts so far are other work of this
        # process (a `prise eval`-like call in a notebook or a test), not this run's
        RUN_CLOCK.counts.clear()
        RUN_CLOCK.mark("fit_setup")

    def on_train_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.mark("train_start")
        self._first_step = trainer.global_step

    def on_validation_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.begin("validation")

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.end("validation")

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        RUN_CLOCK.mark("train_end")

    def teardown(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if stage != "fit" or trainer.fast_dev_run or not trainer.is_global_zero:
            return
        steps = trainer.global_step - (
            self._first_step if self._first_step is not None else trainer.global_step
        )
        path = run_dir(trainer) / TIMING_FILE
        write_text_atomic(path, json.dumps(add_segment(path, segment(RUN_CLOCK, steps)), indent=1))
