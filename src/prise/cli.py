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
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("MUJOCO_GL", "egl")

from lightning.pytorch import LightningModule, Trainer  # noqa: E402
from lightning.pytorch.cli import LightningCLI, SaveConfigCallback  # noqa: E402
from lightning.pytorch.loggers import CSVLogger, WandbLogger  # noqa: E402
from lightning.pytorch.utilities import rank_zero_only  # noqa: E402

# Imported so that short class names (`PrisePretraining`, `DemoDataModule`) resolve in configs.
import prise.callbacks.code_usage_plot  # noqa: E402,F401
import prise.callbacks.rollout_evaluation  # noqa: E402,F401
import prise.callbacks.skill_tokenization  # noqa: E402,F401
import prise.data.datamodule  # noqa: E402,F401
import prise.lit.bc_policy  # noqa: E402,F401
import prise.lit.pretraining  # noqa: E402,F401
import prise.lit.skill_policy  # noqa: E402,F401
from prise.tracking.run_naming import RunName, run_folder, suite_of, task_set_label  # noqa: E402
from prise.tracking.wandb_logger import WandbRunLogger  # noqa: E402


class LoggerSaveConfigCallback(SaveConfigCallback):
    """Writes ``config.yaml`` into the run folder and, under wandb, uploads the full resolved config
    (wandb only sees what is pushed into ``run.config``)."""

    def save_config(self, trainer: Trainer, pl_module: LightningModule, stage: str) -> None:
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.experiment.config.update(self.config.as_dict(), allow_val_change=True)


RUN_FOLDER_ENV = "PRISE_RUN_FOLDER"


def point_csv_logger(csv: CSVLogger, folder: Path) -> None:
    """Make ``csv`` log into ``folder`` (= ``save_dir/name/version``), before it writes anything."""
    # Lightning's CSVLogger reads _save_dir, its Fabric base class _root_dir: set both
    csv._save_dir = csv._root_dir = str(folder.parent.parent)
    csv._name, csv._version = folder.parent.name, folder.name


class PriseCLI(LightningCLI):
    """LightningCLI with PRISE's defaults: any LightningModule / LightningDataModule by class path,
    and run folders and wandb runs named after what runs (`prise.tracking.run_naming`)."""

    def before_fit(self) -> None:
        self.name_run()

    def before_validate(self) -> None:
        self.name_run()

    def before_test(self) -> None:
        self.name_run()

    def name_run(self) -> None:
        """Choose the run folder (``<save_dir>/<experiment>/<run name>``) and name the wandb run.

        ``fit --ckpt_path last`` continues the newest folder of that name; ``validate``/``test``
        with a checkpoint file write into that checkpoint's run folder. A logger ``version`` set
        in the config wins."""
        cfg = self.config[self.subcommand]
        ckpt, seed = cfg.get("ckpt_path"), cfg.get("seed_everything")
        tasks = list(getattr(self.datamodule, "tasks", []) or [])
        run = RunName(
            method=str(getattr(self.model, "method_name", type(self.model).__name__.lower())),
            suite=suite_of(tasks, getattr(self.datamodule, "data_dir", "")),
            tasks=task_set_label(tasks),
            seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        )
        loggers = self.trainer.loggers
        csv = next((lg for lg in loggers if isinstance(lg, CSVLogger)), None)
        folder: Path | None = None
        if csv is not None:
            if csv._version is None:
                folder = self._choose_folder(Path(csv.root_dir), run.name, ckpt)
                point_csv_logger(csv, folder)
            else:
                folder = Path(csv.log_dir)
        if rank_zero_only.rank != 0:
            return  # only rank 0 writes: its folder is what counts (checkpoint paths are broadcast)
        for lg in loggers:
            if isinstance(lg, WandbRunLogger):
                lg.set_run(run.name, run.group, folder or Path(lg.save_dir or "runs") / run.name)

    def _choose_folder(self, root: Path, name: str, ckpt: str | None) -> Path:
        if self.subcommand != "fit" and ckpt and Path(ckpt).parent.name == "checkpoints":
            return Path(ckpt).resolve().parent.parent
        # DDP processes that Lightning starts from this one inherit its choice (they start later,
        # when the folder may already exist)
        owner, _, inherited = os.environ.get(RUN_FOLDER_ENV, "").partition(":")
        if inherited and owner == str(os.getppid()):
            return Path(inherited)
        folder = run_folder(root, name, resume=ckpt == "last")
        os.environ[RUN_FOLDER_ENV] = f"{os.getpid()}:{folder}"
        return folder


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
