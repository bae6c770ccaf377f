"""`CodeUsagePlot`: the codebook usage histogram of each stage-I epoch, as a PNG (and in wandb)."""

from __future__ import annotations

import lightning.pytorch as pl

from prise.callbacks.plots import bar_plot, log_image
from prise.callbacks.run_folder import run_dir


class CodeUsagePlot(pl.Callback):
    """Save ``plots/code_usage.png`` after every ``every_n_epochs`` training epochs (rank 0).

    Args:
        every_n_epochs: how often to redraw the plot.
    """

    def __init__(self, every_n_epochs: int = 1) -> None:
        self.every_n_epochs = every_n_epochs

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if (
            trainer.fast_dev_run
            or not trainer.is_global_zero
            or (trainer.current_epoch + 1) % self.every_n_epochs
        ):
            return
        counts = pl_module.model.quantizer.counts.cpu()  # this epoch's assignments
        share = (counts / counts.sum().clamp(min=1)).tolist()
        path = bar_plot(run_dir(trainer) / "plots" / "code_usage.png", list(range(len(share))), share,
                        f"Codebook usage, epoch {trainer.current_epoch}", "code", "share of steps")  # fmt: skip
        log_image(trainer, "stage1/code_usage", path)
