"""`CodeUsagePlot`: codebook usage during stage I, as PNGs in the run folder (and in wandb)."""

from __future__ import annotations

from typing import Any

import lightning.pytorch as pl

from prise.actions.prise.quantizer import codes_used, perplexity
from prise.training.callbacks.plots import bar_plot, line_plot, log_image
from prise.training.callbacks.run_folder import run_dir


class CodeUsagePlot(pl.Callback):
    """After every ``every_n_epochs`` training epochs (rank 0): ``plots/code_usage.png``, the share
    of steps assigned to each code in that epoch, and ``plots/code_usage_over_training.png``, the
    codes in use and the codebook perplexity of every epoch so far (its history is kept in
    checkpoints, so a resumed run's curve continues).

    Args:
        every_n_epochs: how often to redraw the plots.
    """

    def __init__(self, every_n_epochs: int = 1) -> None:
        self.every_n_epochs = every_n_epochs
        self.history: list[dict[str, Any]] = []

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if (
            trainer.fast_dev_run
            or not trainer.is_global_zero
            or (trainer.current_epoch + 1) % self.every_n_epochs
        ):
            return
        counts = pl_module.model.quantizer.counts.cpu()  # this epoch's assignments
        share = (counts / counts.sum().clamp(min=1)).numpy()
        self.history.append(
            {
                "epoch": trainer.current_epoch,
                "step": trainer.global_step,
                "codes_in_use": codes_used(counts),
                "perplexity": float(perplexity(counts)),
            }
        )
        folder = run_dir(trainer) / "plots"
        path = bar_plot(
            folder / "code_usage.png",
            list(range(len(share))),
            share.tolist(),
            f"Codebook usage, epoch {trainer.current_epoch}",
            "code",
            "share of steps",
        )
        log_image(trainer, "stage1/code_usage", path)
        epochs = [h["epoch"] for h in self.history]
        series = {k: (epochs, [h[k] for h in self.history]) for k in ("codes_in_use", "perplexity")}
        path = line_plot(
            folder / "code_usage_over_training.png", series, "Codebook usage over training", "epoch", "codes"
        )
        log_image(trainer, "stage1/code_usage_over_training", path)

    def state_dict(self) -> dict[str, Any]:
        return {"history": self.history}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.history = list(state_dict.get("history", []))
