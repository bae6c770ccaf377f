"""`RolloutEvaluation`: success rates by rolling policies out in the environments the demos came from.

Every ``every_n_epochs`` training epochs, at the end of fit, and in ``prise validate``, it plays
``episodes_per_task`` episodes per task (`prise.eval.evaluate`), split across DDP ranks, gathers
them, logs per-task and mean success and episode length, saves one video per task, and appends
the evaluation to ``<run dir>/eval/results.json`` (`prise.eval.results.ResultsFile`). The tasks
and their environments come from the module itself (its checkpoint carries them), so a
checkpoint evaluates the same with or without its demo files.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
import torch.distributed as dist
from lightning.pytorch.loggers import WandbLogger

from prise.core.atomic_write import free_path
from prise.core.config_error import ConfigError
from prise.core.phase_clock import RUN_CLOCK
from prise.envs.factory import check_step_limit
from prise.eval.results import RESULTS_FILE, Evaluation, ResultsError, ResultsFile, TaskResult
from prise.eval.rollout_progress import RolloutProgress, evaluation_line
from prise.eval.rollouts import EpisodeRow, TaskEnvs, evaluate
from prise.eval.videos import save_gif
from prise.training.callbacks.plots import line_plot, log_image
from prise.training.callbacks.run_folder import run_dir


class RolloutEvaluation(pl.Callback):
    """Evaluate a policy by rollouts, the paper's way (success rate per task, mean over tasks).

    Args:
        episodes_per_task: episodes per task and evaluation (split across DDP ranks).
        every_n_epochs: evaluate after every this many training epochs (0: only at the end).
        every_n_steps: evaluate after every this many optimizer steps instead (0: off; the paper's
            few-shot protocol: every 3,000 of 30,000 steps).
        tasks: task names to evaluate (default: every task the module was trained on).
        num_envs: environments stepped together (the policy's batch; more amortizes its cost).
        workers: worker processes the environments are spread over (0: all in this process;
            default: one core left for the policy, ``cpu_count - 1``, at least 1).
        max_steps: episode step limit (default: the environment's own: 500 for MetaWorld, 600 for
            LIBERO as in the authors' evaluation; LIBERO's can be raised, MetaWorld's cannot).
        seed: seed of the evaluation goal variations (independent of the training seed).
        video: save one episode per task as a GIF (and log it to wandb when active).
        video_every_n_evals: record every this many evaluations (1: all). On CPU machines a video
            costs about as much as the evaluation's other 40 episodes (software rendering).
        agent_options: options of the module's rollout agent, e.g. ``{max_open_loop: 3}`` for a
            skill policy (play at most that many codes of a token before re-planning).
        method: the name written to results.json (default: the module's ``method_name``).
    """

    def __init__(
        self,
        episodes_per_task: int = 10,
        every_n_epochs: int = 1,
        every_n_steps: int = 0,
        tasks: list[str] | None = None,
        num_envs: int = 10,
        workers: int | None = None,
        max_steps: int | None = None,
        seed: int = 1000,
        video: bool = True,
        video_every_n_evals: int = 1,
        agent_options: dict[str, Any] | None = None,
        method: str | None = None,
    ) -> None:
        for name, value, least in (
            ("every_n_epochs", every_n_epochs, 0),
            ("every_n_steps", every_n_steps, 0),
            ("episodes_per_task", episodes_per_task, 1),
            ("num_envs", num_envs, 1),
        ):
            if value < least:
                raise ConfigError(f"RolloutEvaluation {name}={value}: expected an integer >= {least}")
        self.episodes_per_task, self.every_n_epochs, self.tasks = episodes_per_task, every_n_epochs, tasks
        self.every_n_steps = every_n_steps
        self.num_envs, self.max_steps, self.seed = num_envs, max_steps, seed
        self.video, self.agent_options, self.method = video, dict(agent_options or {}), method
        self.video_every_n_evals = max(1, video_every_n_evals)
        self.envs = TaskEnvs(workers, renderable=video)  # one pool for the run's evaluations
        self.last_evaluated_step: int | None = None
        self.history: list[Evaluation] = []
        self.finished = False
        self._seconds = 0.0  # wall time of the last evaluation's rollouts (logged as eval/seconds)
        self._loaded: tuple[int, int] | None = None  # (epoch, step) of a checkpoint given to validate

    # --- settings the module's tasks decide, checked before training ---------------------------
    def on_fit_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._check_tasks(pl_module)

    def on_validation_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn == "validate":
            self._check_tasks(pl_module)

    def _check_tasks(self, pl_module: pl.LightningModule) -> list[str]:
        known = {t.name: t for t in pl_module.eval_tasks}
        names = self.tasks or list(known)
        unknown = [t for t in names if t not in known]
        if unknown or not names:
            raise ConfigError(
                f"RolloutEvaluation tasks {unknown or names} are not among the module's tasks {list(known)}"
            )
        for name in names:
            try:
                check_step_limit(name, known[name].env_args, self.max_steps)
            except ConfigError as err:
                raise ConfigError(f"RolloutEvaluation {err}") from None  # the CLI prints the innermost
        return names

    # --- scheduling -----------------------------------------------------------------------------
    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        by_epoch = self.every_n_epochs and not self.every_n_steps
        if by_epoch and (trainer.current_epoch + 1) % self.every_n_epochs == 0:
            self.evaluate(trainer, pl_module)

    def on_train_batch_end(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, outputs: Any, batch: Any, batch_idx: int
    ) -> None:
        step = trainer.global_step
        if self.every_n_steps and step % self.every_n_steps == 0 and self.last_evaluated_step != step:
            self.evaluate(trainer, pl_module)

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self.finished = True  # results.json says so: `prise-report` and the study rely on it
        if self.last_evaluated_step != trainer.global_step:
            self.evaluate(trainer, pl_module)
        elif trainer.is_global_zero and self.history and not trainer.fast_dev_run:
            self._write_results(trainer)

    def on_validation_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn == "validate":
            self.evaluate(trainer, pl_module)

    def teardown(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        self.envs.close()

    def on_exception(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, exception: BaseException
    ) -> None:
        self.envs.close()

    def on_load_checkpoint(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if trainer.state.fn != "fit":
            self._loaded = (int(checkpoint.get("epoch", 0)), int(checkpoint.get("global_step", 0)))

    def state_dict(self) -> dict[str, Any]:
        return {
            "history": [e.to_dict() for e in self.history],
            "last_evaluated_step": self.last_evaluated_step,
            "finished": self.finished,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.history = [Evaluation.from_dict(e) for e in state_dict.get("history", [])]
        self.last_evaluated_step = state_dict.get("last_evaluated_step")
        self.finished = bool(state_dict.get("finished", False))

    # --- one evaluation -----------------------------------------------------------------------------
    def evaluate(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> Evaluation:
        """Roll out every task (this rank's share of the episodes), gather, log, write (rank 0)."""
        with RUN_CLOCK.measure("eval/other"):
            RUN_CLOCK.count("evaluations")
            return self._evaluate(trainer, pl_module)

    @torch.no_grad()
    def _evaluate(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> Evaluation:
        known = {t.name: t for t in pl_module.eval_tasks}
        names = self._check_tasks(pl_module)
        rank, world = trainer.global_rank, trainer.world_size
        was_training = pl_module.training
        # rollouts take a while and the training bar stands still: what runs, a bar of episodes (rank 0)
        epoch, step = self._loaded or (trainer.current_epoch, trainer.global_step)
        label = f"eval step {step}"
        mine = list(range(self.episodes_per_task))[rank::world]
        progress = RolloutProgress(
            label, len(names), self.episodes_per_task, len(mine), trainer.is_global_zero
        )
        pl_module.eval()
        try:
            # the policy acts at the precision it trains at (e.g. bf16 autocast under bf16-mixed)
            with trainer.precision_plugin.forward_context(), progress:
                rollouts = evaluate(
                    pl_module,
                    [known[t] for t in names],
                    mine,
                    self.seed,
                    self.envs,
                    self.num_envs,
                    self.max_steps,
                    self.agent_options,
                    video=self.video
                    and rank == 0
                    and (len(self.history) + 1) % self.video_every_n_evals == 0,
                    progress=progress,
                )
        except BaseException:
            self.envs.close()
            raise
        finally:
            pl_module.train(was_training)
        self._seconds = progress.seconds
        rows = _gather(rollouts.episodes, world)
        source = "fit" if trainer.state.fn == "fit" else "validate"  # `validate` is the only other caller
        result = Evaluation(epoch, step, {t: TaskResult.of(rows.get(t, [])) for t in names}, source)
        self.last_evaluated_step = trainer.global_step
        self.history.append(result)
        if trainer.is_global_zero:
            best = max(e.mean_success for e in self.history)
            print(evaluation_line(label, result.mean_success, len(names), self._seconds, best), flush=True)
        if trainer.is_global_zero and not trainer.fast_dev_run:  # a dry run checks the path, writes nothing
            self._write(trainer, result, rollouts.videos)
        return result

    def _write(self, trainer: pl.Trainer, result: Evaluation, videos: dict[str, list[np.ndarray]]) -> None:
        out = run_dir(trainer) / "eval"
        with RUN_CLOCK.measure("eval/video"):
            for task, frames in videos.items():
                path = save_gif(out / "videos" / f"{task}_step{result.step}.gif", frames)
                for logger in trainer.loggers:
                    if isinstance(logger, WandbLogger):
                        import wandb

                        logger.experiment.log(
                            {f"eval/video/{task}": wandb.Video(str(path), format="gif")}, step=result.step
                        )
        self._write_results(trainer)
        metrics = {"eval/mean_success": result.mean_success, "eval/seconds": self._seconds}
        for task, r in result.tasks.items():
            metrics[f"eval/success/{task}"] = r.success_rate
            metrics[f"eval/length/{task}"] = r.mean_length
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=result.step)
        self._plot(trainer, out)

    def _write_results(self, trainer: pl.Trainer) -> None:
        """Write results.json, never losing an evaluation already in it: fit's own evaluations come
        from this callback's history (restored on resume), any others (a `validate`) are kept; a
        `validate` adds its evaluation to what the file holds."""
        module = trainer.lightning_module
        path = run_dir(trainer) / "eval" / RESULTS_FILE
        try:
            before: ResultsFile | None = ResultsFile.read(path) if path.is_file() else None
        except ResultsError:
            before = None  # unreadable: it is kept beside, not overwritten
            path.replace(free_path(path.with_name(f"{path.stem}.unreadable{path.suffix}")))
        if trainer.state.fn == "fit":
            kept = [e for e in before.evaluations if e.source != "fit"] if before else []
            evaluations = kept + list(self.history)
        else:
            evaluations = [*before.evaluations, self.history[-1]] if before else list(self.history)
        # a later `validate` (from a checkpoint saved before the end) must not unmark a finished run
        finished_before = bool(before and before.finished)
        ResultsFile(
            method=self.method or getattr(module, "method_name", type(module).__name__),
            seed=int(os.environ.get("PL_GLOBAL_SEED", -1)),
            episodes_per_task=self.episodes_per_task,
            eval_seed=self.seed,
            finished=self.finished or finished_before,
            evaluations=evaluations,
        ).write(path)

    def _plot(self, trainer: pl.Trainer, out: Path) -> None:
        """Success rate over training, mean and per task: ``plots/success_rate.png``, and to wandb."""
        steps = [h.step for h in self.history]
        series = {"mean": (steps, [h.mean_success for h in self.history])}
        for task in self.history[-1].tasks:
            series[task] = (
                steps,
                [h.tasks[task].success_rate if task in h.tasks else np.nan for h in self.history],
            )
        path = line_plot(
            out.parent / "plots" / "success_rate.png",
            series,
            "Rollout success rate",
            "training step",
            "success rate",
        )
        log_image(trainer, "plots/success_rate", path)


def _gather(local: dict[str, list[EpisodeRow]], world: int) -> dict[str, list[EpisodeRow]]:
    """Every rank's rows, merged and sorted by episode (every rank gets all of them)."""
    if world == 1 or not (dist.is_available() and dist.is_initialized()):
        return local
    parts: list[Any] = [None] * world
    dist.all_gather_object(parts, local)
    merged: dict[str, list[EpisodeRow]] = {}
    for part in parts:
        for task, rows in part.items():
            merged.setdefault(task, []).extend(rows)
    return {t: sorted(rows) for t, rows in merged.items()}
