"""What every PRISE LightningModule shares: one `_step` for training and validation, and Adam
over the parameters that are not frozen."""

from __future__ import annotations

from typing import Any

import lightning.pytorch as pl
import torch


class PriseLightningModule(pl.LightningModule):
    """Base class: subclasses implement ``_step(batch, split) -> loss`` and have ``lr`` and
    ``weight_decay`` hyperparameters."""

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        raise NotImplementedError

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._step(batch, "val")

    def configure_optimizers(self) -> torch.optim.Optimizer:
        params = [p for p in self.parameters() if p.requires_grad]  # frozen parts stay out
        return torch.optim.Adam(params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
