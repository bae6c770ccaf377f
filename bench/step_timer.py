"""What the training benchmarks share: a callback timing the training batches after a warm-up,
and a CPU `pl.Trainer` with nothing else attached (no logger, checkpoint, progress bar or summary).

    timer = StepTimer(warmup)
    bare_trainer(warmup + steps, timer).fit(model, datamodule=dm)
    steps / timer.seconds

and, below Lightning, `torch_loop_rate`: the same module's loss, backward and optimizer step in a
plain PyTorch loop (what the Lightning loop itself costs is the difference).
"""

from __future__ import annotations

import time
from typing import Any

import lightning.pytorch as pl
import torch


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


def _epochs(loader: Any) -> Any:
    """The loader's batches, epoch after epoch, each epoch loaded anew (as Lightning's loop does;
    `itertools.cycle` would replay the first epoch's batches from memory)."""
    while True:
        yield from loader


def torch_loop_rate(model: pl.LightningModule, loader: Any, steps: int, warmup: int) -> float:
    """Training steps per second of ``model``'s ``_step`` loss (its logging off), backward and
    optimizer step in a plain PyTorch loop over ``loader``: a module whose loss needs no
    fit-time hook (BC, ACT)."""
    model.log_losses = lambda *args, **kwargs: None  # type: ignore[method-assign]  (needs a trainer)
    optimizer = model.configure_optimizers()
    assert isinstance(optimizer, torch.optim.Optimizer), "one optimizer, no scheduler"
    model.train()
    batches = _epochs(loader)
    start = 0.0
    for i in range(warmup + steps):
        if i == warmup:
            start = time.perf_counter()
        loss = model._step(next(batches), "train")
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return steps / (time.perf_counter() - start)
