"""`prise fit|validate|test --config FILE`: the LightningCLI of the framework.

Models and datamodules are chosen by ``class_path`` in the config (subclass mode), so every
``__init__`` argument of a LightningModule is a documented config option. What a model must know
of its data (``data_spec``) is linked from the datamodule. Every run gets a `ModelCheckpoint`
(``--checkpoint.*``; ``last.ckpt`` kept) and a run folder named after what runs:

    runs/<experiment>/<method>-<suite>-<tasks>-s<seed>/      (default)
    DIR/<method>-<suite>-<tasks>-s<seed>/                    (--trainer.default_root_dir=DIR)

    prise fit --config configs/metaworld/pretrain_state.yaml
    prise fit --config configs/metaworld/pretrain.yaml --print_config
    prise eval --ckpt_path runs/.../checkpoints/last.ckpt --episodes 20
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
from jsonargparse import Namespace  # noqa: E402
from lightning.pytorch import LightningModule, Trainer  # noqa: E402
from lightning.pytorch.callbacks import ModelCheckpoint  # noqa: E402
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI, SaveConfigCallback  # noqa: E402
from lightning.pytorch.loggers import CSVLogger, WandbLogger  # noqa: E402
from lightning.pytorch.utilities import rank_zero_only  # noqa: E402

# Imported so that the short name of every module, datamodule and callback (`PrisePretraining`,
# `ActPolicy`, `DemoDataModule`, `RolloutEvaluation`) resolves, e.g. `--model.help ActPolicy`.
import prise.actions.prise.pretraining  # noqa: E402,F401
import prise.data.datamodule  # noqa: E402,F401
import prise.policies.act.policy  # noqa: E402,F401
import prise.policies.bc.policy  # noqa: E402,F401
import prise.policies.prise.skill_policy  # noqa: E402,F401
import prise.training.callbacks.code_usage_plot  # noqa: E402,F401
import prise.training.callbacks.rollout_evaluation  # noqa: E402,F401
import prise.training.callbacks.skill_tokenization  # noqa: E402,F401
from prise.actions.prise.stage1_record import read_stage1  # noqa: E402
from prise.actions.registry import UnknownRepresentationError  # noqa: E402
from prise.cli.known_noise import quiet_known_noise  # noqa: E402
from prise.cli.parse_error import short_parse_error  # noqa: E402
from prise.core.atomic_write import FileWriteError  # noqa: E402
from prise.core.config_error import ConfigError  # noqa: E402
from prise.core.user_warning import warn_user  # noqa: E402
from prise.core.video_file import VideoFileError  # noqa: E402
from prise.data.demo_file import DemoFileError  # noqa: E402
from prise.data.task_files import TaskListError  # noqa: E402
from prise.eval.results import ResultsError  # noqa: E402
from prise.sources.lerobot.layout import LeRobotFormatError  # noqa: E402
from prise.training.atomic_checkpoint_io import AtomicCheckpointIO  # noqa: E402
from prise.training.callbacks.random_state import RandomStateCheckpoint  # noqa: E402
from prise.training.callbacks.run_timing import RunTiming  # noqa: E402
from prise.training.checkpoint_file import CheckpointFileError, unreadable_checkpoint  # noqa: E402
from prise.training.module import NonFiniteLossError  # noqa: E402
from prise.training.tracking.csv_logger import RunCSVLogger  # noqa: E402
from prise.training.tracking.run_naming import (  # noqa: E402
    RunBusyError,
    RunName,
    claim_run_folder,
    suite_of,
    task_set_label,
)
from prise.training.tracking.wandb_logger import WandbRunLogger  # noqa: E402

RUN_FOLDER_ENV = "PRISE_RUN_FOLDER"


quiet_known_noise()


class LoggerSaveConfigCallback(SaveConfigCallback):
    """Writes ``config.yaml`` into the run folder and, under wandb, uploads the full resolved config
    (wandb only sees what is pushed into ``run.config``)."""

    def save_config(self, trainer: Trainer, pl_module: LightningModule, stage: str) -> None:
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.experiment.config.update(self.config.as_dict(), allow_val_change=True)


class PriseCLI(LightningCLI):
    """LightningCLI with PRISE's defaults: any LightningModule / LightningDataModule by class path,
    ``data_spec`` linked from the datamodule, a checkpoint callback, and run folders and wandb runs
    named after what runs (`prise.training.tracking.run_naming`)."""

    @staticmethod
    def subcommands() -> dict[str, set[str]]:
        """fit, validate and test: no module here has a ``predict_step``, so ``predict`` is not offered."""
        return {k: v for k, v in LightningCLI.subcommands().items() if k != "predict"}

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        parser.add_argument(
            "--experiment",
            type=str,
            default="default",
            help="runs go to <logger save_dir>/<experiment>/<run name> (see --trainer.default_root_dir)",
        )
        parser.link_arguments(
            "data", "model.init_args.data_spec", compute_fn=_data_spec, apply_on="instantiate"
        )
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults({"checkpoint.save_last": True})

    def parse_arguments(self, parser: LightningArgumentParser, args: Any) -> None:
        """jsonargparse's report of a bad key or value, cut to one ``prise: error:`` line (all of it
        with ``PRISE_DEBUG=1``)."""
        if os.environ.get("PRISE_DEBUG"):
            super().parse_arguments(parser, args)
            return
        report = io.StringIO()
        try:
            with contextlib.redirect_stderr(report):
                super().parse_arguments(parser, args)
        except SystemExit as exit:
            line = short_parse_error(report.getvalue()) if exit.code else None
            sys.stderr.write(f"prise: error: {line}\n" if line else report.getvalue())
            raise
        sys.stderr.write(report.getvalue())

    def _parse_ckpt_path(self) -> None:
        """Lightning reads ``--ckpt_path``'s hyperparameters while parsing; a truncated file
        would end there in torch's bare ``OSError``, so it is read here first (memory-mapped: only
        its index is read twice)."""
        sub = self.config.get("subcommand")
        ckpt = self.config[sub].get("ckpt_path") if sub else None
        if ckpt and Path(ckpt).is_file():
            try:
                torch.load(ckpt, weights_only=True, map_location="cpu", mmap=True)
            except Exception as err:  # torch raises several types for a truncated or foreign file
                raise unreadable_checkpoint(Path(ckpt), err) from None
        super()._parse_ckpt_path()

    def before_instantiate_classes(self) -> None:
        """Check what the user named before anything is built (so an error names it plainly,
        not inside jsonargparse's report), and keep dry runs from writing checkpoints."""
        cfg = self.config[self.subcommand] if self.subcommand else self.config
        init = cfg.model.get("init_args") if cfg.get("model") else None
        if init is not None and init.get("pretrained") and not init.get("stage1"):
            read_stage1(init.pretrained)  # raises with the path and what was expected
        max_steps = cfg.trainer.get("max_steps")
        if isinstance(max_steps, int) and max_steps < -1:
            raise ConfigError(f"trainer.max_steps={max_steps}: expected a step count >= 0 (or -1: no limit)")
        if cfg.trainer.get("fast_dev_run"):
            cfg.checkpoint.save_last = False  # Lightning still writes last.ckpt in a dry run otherwise
        _say_slow_precision(str(cfg.trainer.get("accelerator")), str(cfg.trainer.get("precision")))

    def _run_subcommand(self, subcommand: str) -> None:
        try:
            super()._run_subcommand(subcommand)
        finally:  # the run folder is free again once its run ends (in-process callers run several)
            lock = getattr(self, "run_lock", None)
            if lock is not None:
                lock.release()

    def before_fit(self) -> None:
        self.name_run()
        self.trainer.callbacks.append(RunTiming())  # <run>/timing.json: wall time by phase
        self.trainer.callbacks.append(RandomStateCheckpoint())  # a resume continues the random stream

    def before_validate(self) -> None:
        self.name_run()

    def before_test(self) -> None:
        self.name_run()

    def name_run(self) -> None:
        self.trainer.strategy.checkpoint_io = AtomicCheckpointIO()  # never a truncated checkpoint
        self._name_run()

    def _name_run(self) -> None:
        """Choose the run folder and point the CSV and wandb loggers at it (new logger objects,
        built with their public arguments, replace the configured ones).

        ``fit --ckpt_path last`` continues the newest folder of that name; ``validate``/``test``
        with a checkpoint file write into that checkpoint's run folder."""
        cfg = self.config[self.subcommand]
        ckpt, seed = cfg.get("ckpt_path"), cfg.get("seed_everything")
        tasks = list(getattr(self.datamodule, "tasks", []) or [])
        eval_tasks = getattr(self.datamodule, "eval_tasks", None)
        env_args = [t.env_args for t in eval_tasks()] if callable(eval_tasks) else []
        run = RunName(
            method=str(getattr(self.model, "method_name", type(self.model).__name__.lower())),
            suite=suite_of(env_args, getattr(self.datamodule, "data_dir", "")),
            tasks=task_set_label(tasks),
            seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        )
        loggers = list(self.trainer.loggers)
        csv = next((lg for lg in loggers if isinstance(lg, CSVLogger)), None)
        if csv is None:
            return
        root_dir = cfg.trainer.get("default_root_dir")
        root = Path(root_dir) if root_dir else Path(csv.save_dir) / str(cfg.get("experiment") or "default")
        folder = self._choose_folder(root, run.name, ckpt)
        others = [lg for lg in loggers if lg is not csv]
        # fit appends to metrics.csv (a resume continues it); validate/test write files of their own
        suffix = "" if self.subcommand == "fit" else f"_{self.subcommand}"
        flush = next(
            (
                int(lg.init_args.get("flush_logs_every_n_steps") or 100)
                for lg in cfg.trainer.logger or []
                if isinstance(lg, Namespace) and str(lg.get("class_path", "")).endswith("CSVLogger")
            ),
            100,
        )
        new_csv = RunCSVLogger(folder, f"metrics{suffix}.csv", f"hparams{suffix}.yaml", flush)
        if rank_zero_only.rank == 0:  # only rank 0 logs to wandb
            others = [
                lg.for_run(run.name, run.group, folder) if isinstance(lg, WandbRunLogger) else lg
                for lg in others
            ]
        self.trainer.loggers = [new_csv, *others]  # the CSV logger first: its folder is the run's

    def _choose_folder(self, root: Path, name: str, ckpt: str | None) -> Path:
        if self.subcommand != "fit" and ckpt and Path(ckpt).parent.name == "checkpoints":
            return Path(ckpt).resolve().parent.parent
        # DDP processes that Lightning starts from this one inherit its choice (they start later,
        # when the folder may already exist)
        # (only a DDP child, LOCAL_RANK > 0, inherits: any other process that this one starts,
        # e.g. a test's subprocess, chooses its own)
        owner, _, inherited = os.environ.get(RUN_FOLDER_ENV, "").partition(":")
        if inherited and owner == str(os.getppid()) and int(os.environ.get("LOCAL_RANK", "0") or 0) > 0:
            return Path(inherited)
        folder, self.run_lock = claim_run_folder(root, name, resume=ckpt == "last")
        if folder.name != name and not (ckpt == "last" and (folder / "checkpoints").is_dir()):
            # configs that name the run's folder (a stage-I checkpoint's path) still read the earlier one
            warn_user(
                f"{root / name} holds an earlier run; this one writes to {folder} (configs that name "
                f"{root / name}/... keep reading the earlier run's files)"
            )
        os.environ[RUN_FOLDER_ENV] = f"{os.getpid()}:{folder}"
        return folder


def _say_slow_precision(accelerator: str, precision: str) -> None:
    """bf16 autocast on a CPU without bf16 units is emulated: a LIBERO stage-I step took 6.3x as
    long under bf16-mixed as under 32-true on this project's 2-core machine (docs/PERFORMANCE.md)."""
    on_cpu = accelerator == "cpu" or (accelerator == "auto" and not torch.cuda.is_available())
    if on_cpu and precision.startswith("bf16"):
        warn_user(
            f"trainer.precision={precision} on the CPU: bf16 is emulated there and was 6x slower than "
            "32-true in our measurement; add --trainer.precision=32-true (configs/common/cpu.yaml sets it)"
        )


def _data_spec(datamodule: object) -> dict | None:
    return getattr(datamodule, "data_spec", None)


def cli_main(args: list[str] | None = None, run: bool = True) -> PriseCLI:
    """Entry point of `prise fit|validate|test`; ``args`` and ``run`` let tests drive it in-process."""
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


# Mistakes a user can fix (a path, a file, a setting): one line naming the culprit, no traceback
# (PRISE_DEBUG=1 shows it). Anything else is a bug and keeps its traceback.
EXPECTED_ERRORS = (
    ConfigError,
    FileWriteError,
    DemoFileError,
    LeRobotFormatError,
    VideoFileError,
    FileNotFoundError,
    CheckpointFileError,
    NonFiniteLossError,
    RunBusyError,
    ResultsError,
    TaskListError,
    UnknownRepresentationError,
)


def _expected_cause(err: BaseException) -> BaseException | None:
    """The innermost expected error behind ``err`` (jsonargparse and Lightning wrap them)."""
    found, seen = None, set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        if isinstance(err, EXPECTED_ERRORS):
            found = err
        err = err.__cause__ or (None if err.__suppress_context__ else err.__context__)  # `from None` ends it
    return found


def run(argv: list[str] | None = None) -> int:
    """`prise fit|validate|test ARGS`: an expected mistake ends in one line, ``prise: error: ...``."""
    try:
        cli_main(argv)
    except Exception as err:
        cause = _expected_cause(err)
        if "wandb" in sys.modules:  # close a run the failure left open, marked failed
            sys.modules["wandb"].finish(exit_code=1)
        if cause is None or os.environ.get("PRISE_DEBUG"):
            raise
        print(f"prise: error: {cause}", file=sys.stderr)
        return 1
    return 0
