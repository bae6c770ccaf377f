"""What several tests build the same way: the path of the session's stage-I checkpoint
(`stage1_run` in conftest.py), a small state-only datamodule on its demos, and a quiet CPU trainer and a
short fit with rollouts. One copy, so a change of the tests' scale is made once."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
from lightning.pytorch.loggers import CSVLogger

from prise.data.datamodule import DemoDataModule
from prise.training.callbacks.rollout_evaluation import RolloutEvaluation
from prise.training.tracking.run_naming import STAGE1_CKPT

FEWSHOT_TASK = "reach-v3"  # the few-shot tests' task, one of the pretraining tasks
# The tests' windows and batches: small enough for CPU, long enough for a 4-step history.
STATE_WINDOWS: dict[str, Any] = {
    "history": 4,
    "future": 3,
    "obs_keys": {"state": "state"},
    "batch_size": 32,
    "val_fraction": 0.0,
    "shift_pad": 0,
    "task_embedding": "minilm",
    "max_demos_per_task": 5,
}


def end_rollouts(max_steps: int = 30, **more: Any) -> dict[str, Any]:
    """A `RolloutEvaluation` callback (as `--trainer.callbacks` JSON) evaluating only at the end of
    fit, 2 episodes in-process, no video; ``more`` adds init args."""
    init_args = {"episodes_per_task": 2, "every_n_epochs": 0, "num_envs": 2, "workers": 0}
    return {
        "class_path": "prise.training.callbacks.rollout_evaluation.RolloutEvaluation",
        "init_args": {**init_args, "max_steps": max_steps, "video": False, **more},
    }


# `prise eval` / `prise diagnose` options for a quick check: 2 episodes per task, 2 envs, in-process.
QUICK_ROLLOUTS = ["--episodes", "2", "--num_envs", "2", "--workers", "0"]


def fit_args(config: Path, data: Path, root: Path, *more: str, tasks: str = f"[{FEWSHOT_TASK}]") -> list[str]:
    """``prise fit`` arguments for a 2-step run of ``config`` on ``data`` (one-hot task embedding,
    so no model download), its runs under ``root``; ``more`` are appended (later ones win)."""
    return [
        "fit",
        "--config",
        str(config),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks={tasks}",
        "--data.init_args.task_embedding=onehot",
        f"--trainer.default_root_dir={root}",
        "--trainer.max_steps=2",
        *more,
    ]


def stage1_checkpoint(stage1_run: tuple[pl.Trainer, pl.LightningModule]) -> str:
    """The finished stage-I checkpoint (vocabulary inside) of a `stage1_run`."""
    trainer, _ = stage1_run
    return str(Path(trainer.log_dir) / "checkpoints" / STAGE1_CKPT)


def state_datamodule(
    data: Path, tasks: Sequence[str] = (FEWSHOT_TASK,), setup: bool = True, **overrides: Any
) -> DemoDataModule:
    """A `DemoDataModule` with `STATE_WINDOWS` (``overrides`` replace any of them), set up unless
    ``setup`` is false."""
    dm = DemoDataModule(data, list(tasks), **(STATE_WINDOWS | overrides))
    if setup:
        dm.setup()
    return dm


def quiet_trainer(root: Path | None = None, **overrides: Any) -> pl.Trainer:
    """A CPU `pl.Trainer` with no logger, progress bar or model summary (``overrides`` replace
    any of these) rooted at ``root``."""
    args: dict[str, Any] = {
        "accelerator": "cpu",
        "logger": False,
        "enable_progress_bar": False,
        "enable_model_summary": False,
        "default_root_dir": root,
    }
    return pl.Trainer(**(args | overrides))


def fit_with_rollouts(
    model: pl.LightningModule, data: Path, root: Path, version: str | None = None
) -> pl.Trainer:
    """One epoch on `FEWSHOT_TASK`'s demos, then one 40-step rollout (logged under ``root/fs``)."""
    pl.seed_everything(0)
    dm = state_datamodule(data, setup=False)
    evaluation = RolloutEvaluation(episodes_per_task=1, every_n_epochs=1, num_envs=1, workers=0, max_steps=40)
    trainer = quiet_trainer(
        root, max_epochs=1, logger=CSVLogger(root, name="fs", version=version), callbacks=[evaluation]
    )
    trainer.fit(model, datamodule=dm)
    return trainer


def chunk_token_policy(stage1_run: Any, representation: str, horizon: int, options: dict, **more: Any) -> Any:
    """A small `ChunkTokenPolicy` (decoder width 32, one layer) over the stage-I fixture's run."""
    from prise.policies.chunk_tokens.policy import ChunkTokenPolicy

    return ChunkTokenPolicy(
        stage1_checkpoint(stage1_run),
        representation=representation,
        horizon=horizon,
        representation_options=options,
        width=32,
        depth=1,
        heads=2,
        **more,
    )
