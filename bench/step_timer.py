"""What the training benchmarks share: a callback timing the training batches after a warm-up,
and a CPU `pl.Trainer` with nothing else attached (no logger, checkpoint, progress bar or summary).

    timer = StepTimer(warmup)
    bare_trainer(warmup + steps, timer).fit(model, datamodule=dm)
    steps / timer.seconds
"""

from __future__ import annotations

import time
from typing import Any

import lightning.pytorch as pl


class StepTimer(pl.Callback):
    """Wall time of the training batches from step ``warmup`` on.

    Args:
        warmup: steps left out (first calls, allocations).
    """

    def __init__(self, warmup: int) -> None:
        self.warmup, self.start, self.end = warmup, 0.0, 0.0

    def on_train_batch_start(self, trainer: pl.Trainer, *args: Any) -> None:
        if trainer.global_step == self.warmup and not self.start:
            self.start = time.perf_counter()

    def on_train_batch_end(self, trainer: pl.Trainer, *args: Any) -> None:
        self.end = time.perf_counter()

    @property
    def seconds(self) -> float:
        """Seconds from the first timed batch's start to the last batch's end."""
        return self.end - self.start


def bare_trainer(max_steps: int, timer: StepTimer, **overrides: Any) -> pl.Trainer:
    """A one-device CPU trainer running ``max_steps`` with only ``timer`` attached."""
    args: dict[str, Any] = {
        "accelerator": "cpu",
        "devices": 1,
        "max_steps": max_steps,
        "logger": False,
        "enable_checkpointing": False,
        "enable_progress_bar": False,
        "enable_model_summary": False,
        "callbacks": [timer],
    }
    return pl.Trainer(**(args | overrides))
