"""`prise fit|validate|test --config FILE`: the LightningCLI of the framework.

Models and datamodules are chosen by ``class_path`` in the config (subclass mode), so every
``__init__`` argument of a LightningModule is a documented config option:

    prise fit --config configs/metaworld/pretrain_state.yaml
    prise fit --config configs/metaworld/pretrain.yaml --print_config
    prise fit --help
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("MUJOCO_GL", "egl")

from lightning.pytorch import LightningModule, Trainer  # noqa: E402
from lightning.pytorch.cli import LightningCLI, SaveConfigCallback  # noqa: E402
from lightning.pytorch.loggers import WandbLogger  # noqa: E402

# Imported so that short class names (`PrisePretraining`, `DemoDataModule`) resolve in configs.
import prise.callbacks.code_usage_plot  # noqa: E402,F401
import prise.callbacks.rollout_evaluation  # noqa: E402,F401
import prise.callbacks.skill_tokenization  # noqa: E402,F401
import prise.data.datamodule  # noqa: E402,F401
import prise.lit.bc_policy  # noqa: E402,F401
import prise.lit.pretraining  # noqa: E402,F401
import prise.lit.skill_policy  # noqa: E402,F401


class LoggerSaveConfigCallback(SaveConfigCallback):
    """Writes ``config.yaml`` into the run folder and, under wandb, uploads the full resolved config
    (wandb only sees what is pushed into ``run.config``)."""

    def save_config(self, trainer: Trainer, pl_module: LightningModule, stage: str) -> None:
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.experiment.config.update(self.config.as_dict(), allow_val_change=True)


class PriseCLI(LightningCLI):
    """LightningCLI with PRISE's defaults: any LightningModule / LightningDataModule by class path."""


def cli_main(args: list[str] | None = None, run: bool = True) -> PriseCLI:
    """Entry point of `prise`; ``args`` and ``run`` let tests drive it in-process."""
    return PriseCLI(
        model_class=None,
        datamodule_class=None,
        subclass_mode_model=True,
        subclass_mode_data=True,
        save_config_callback=LoggerSaveConfigCallback,
        save_config_kwargs={"overwrite": True},
        args=args,
        run=run,
        auto_configure_optimizers=False,
    )


def main() -> None:
    cli_main()


if __name__ == "__main__":
    sys.exit(main())
