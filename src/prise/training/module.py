"""What every PRISE LightningModule shares: one `_step` for training and validation, Adam over the
parameters that are not frozen, and the tasks it can be evaluated on, kept in its checkpoints.

A checkpoint of any of these modules is self-contained: its hyperparameters rebuild the network
(``data_spec``, the network spec and, for stage III, the stage-I record), its ``state_dict`` holds
every weight, and ``checkpoint["prise_eval_tasks"]`` names the environments to roll it out in
(env_args, observation keys, task embedding), so evaluating it needs no data file.
"""

from __future__ import annotations

from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch

from prise.core.eval_task import EvalTask

EVAL_TASKS_KEY = "prise_eval_tasks"
MODULE_KEY = "prise_module"  # the class path, so `prise eval` rebuilds a checkpoint with no config


class NonFiniteLossError(FloatingPointError):
    """Training produced a NaN or inf loss; the message names the step and the batch's demos."""


def require_data_spec(data_spec: dict[str, Any] | None, module: str) -> dict[str, Any]:
    """``data_spec`` or a clear error: `prise fit` links it from the datamodule."""
    if data_spec is None:
        raise ValueError(
            f"{module} needs `data_spec` (what it reads: observation shapes, action width, history): "
            "`prise` links it from the datamodule; in code pass `data_spec=datamodule.data_spec`"
        )
    return dict(data_spec)


class PriseLightningModule(pl.LightningModule):
    """Base class: subclasses implement ``_step(batch, split) -> loss`` and ``make_agent``, and have
    ``lr`` and ``weight_decay`` hyperparameters."""

    method_name: str = "policy"  # results.json and run folders are named after it

    def __init__(self) -> None:
        super().__init__()
        self.eval_tasks: list[EvalTask] = []

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        raise NotImplementedError

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        loss = self._step(batch, "train")
        # any rank's non-finite loss stops every rank (one alone would leave the others waiting)
        if self.trainer.strategy.reduce_boolean_decision(not bool(torch.isfinite(loss)), all=False):
            raise NonFiniteLossError(self._describe(batch, loss))
        return loss

    def _describe(self, batch: dict[str, Any], loss: torch.Tensor) -> str:
        where = ""
        if "task_id" in batch and "episode" in batch:
            names = [t.name for t in self.eval_tasks]
            pairs = sorted(
                {(int(t), int(e)) for t, e in zip(batch["task_id"], batch["episode"], strict=True)}
            )
            shown = [f"{names[t] if t < len(names) else t}/demo {e}" for t, e in pairs[:8]]
            where = f"; the batch holds {', '.join(shown)}" + (" ..." if len(pairs) > 8 else "")
        return (
            f"non-finite training loss ({float(loss.detach())}) at step {self.trainer.global_step}{where}. "
            "Training stopped before writing a checkpoint or vocabulary from it: check the data "
            "(`prise-data inspect`) and the learning rate."
        )

    def log_losses(
        self, split: str, values: dict[str, torch.Tensor], batch_size: int, prog_bar: str = "loss"
    ) -> None:
        """Log ``split/name`` for every value (``prog_bar`` also on the progress bar).

        Training steps log only on the steps the trainer writes (every ``log_every_n_steps``, and
        the last of ``max_steps``):
        their other per-step values would be dropped anyway, and on CPU each `self.log` call
        costs about a millisecond, a quarter of a cached stage-III step.
        """
        if split == "train":
            step, trainer = self.global_step + 1, self.trainer
            if step % max(1, trainer.log_every_n_steps) and step != trainer.max_steps:
                return
        for name, value in values.items():
            self.log(
                f"{split}/{name}",
                value,
                batch_size=batch_size,
                prog_bar=name == prog_bar,
                sync_dist=split == "val",
            )

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        self._step(batch, "val")

    def configure_optimizers(self) -> torch.optim.Optimizer:
        params = [p for p in self.parameters() if p.requires_grad]  # frozen parts stay out
        return torch.optim.Adam(
            params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay, fused=True
        )

    def make_agent(self, task_emb: np.ndarray | None, **options: Any) -> Any:
        """A rollout agent over a batch of environments (see `prise.policies.latent_agent.LatentAgent`);
        ``options`` are the agent's own (a skill policy's ``max_open_loop``)."""
        raise NotImplementedError(f"{type(self).__name__} cannot act in an environment")

    # --- the tasks it is evaluated on travel with it ------------------------------------------
    def setup(self, stage: str) -> None:
        dm = self.trainer.datamodule
        if dm is not None and hasattr(dm, "eval_tasks"):
            self.eval_tasks = dm.eval_tasks()

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[EVAL_TASKS_KEY] = [t.to_dict() for t in self.eval_tasks]
        checkpoint[MODULE_KEY] = f"{type(self).__module__}.{type(self).__qualname__}"

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.eval_tasks = [EvalTask.from_dict(t) for t in checkpoint.get(EVAL_TASKS_KEY, [])]
