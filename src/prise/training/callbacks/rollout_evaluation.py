"""`RolloutEvaluation`: success rates by rolling policies out in the environments the demos came from.

Every ``every_n_epochs`` training epochs, at the end of fit, and in ``prise validate``, it plays
``episodes_per_task`` episodes per task (`prise.eval.evaluate`), split across DDP ranks, gathers
them, logs per-task and mean success and episode length, saves one video per task, and appends
the evaluation to ``<run dir>/eval/results.json`` (`prise.eval.results.ResultsFile`). The tasks
and their environments come from the module itself (its checkpoint carries them), so a
checkpoint evaluates the same with or without its demo files.

The training's evaluations play *validation* episodes (``seed``) and pick a checkpoint (the best,
`SelectedCheckpoint`); at the end of fit the picked and the final weights are scored on *test*
episodes of their own seed (``test_seed``), so the reported figure is not the one it was picked by.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
from lightning.pytorch.loggers import WandbLogger

from prise.core.atomic_write import free_path
from prise.core.config_error import ConfigError
from prise.core.phase_clock import RUN_CLOCK
from prise.envs.episode_runner import EpisodeResult
from prise.envs.factory import check_step_limit
from prise.eval.provenance import run_provenance
from prise.eval.results import RESULTS_FILE, TEST_SOURCES, Evaluation, ResultsError, ResultsFile, TaskResult
from prise.eval.rollout_progress import RolloutProgress, evaluation_line
from prise.eval.rollouts import TaskEnvs, evaluate, gather_episodes, gather_plans
from prise.eval.videos import save_video
from prise.training.callbacks.plots import line_plot, log_image
from prise.training.callbacks.run_folder import run_dir
from prise.training.callbacks.selected_checkpoint import SelectedCheckpoint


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
        seed: seed of the validation episodes the training's evaluations play (goal variations;
            independent of the training seed).
        test_episodes_per_task: episodes per task on which the selected and the final checkpoint
            are scored at the end of fit (default: ``episodes_per_task``; 0: no test scoring).
        test_seed: seed of the test episodes (must differ from ``seed``).
        video: save each task's recorded episodes as an mp4 (and log it to wandb as a video when
            active), each frame labelled with the episode, its step and how it ended.
        video_episodes: episodes recorded per task and evaluation (at most ``num_envs``).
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
        test_episodes_per_task: int | None = None,
        test_seed: int = 2000,
        video: bool = True,
        video_episodes: int = 1,
        video_every_n_evals: int = 1,
        agent_options: dict[str, Any] | None = None,
        method: str | None = None,
    ) -> None:
        for name, value, least in (
            ("every_n_epochs", every_n_epochs, 0),
            ("every_n_steps", every_n_steps, 0),
            ("episodes_per_task", episodes_per_task, 1),
            ("num_envs", num_envs, 1),
            ("test_episodes_per_task", test_episodes_per_task or 0, 0),
            ("video_episodes", video_episodes, 1),
        ):
            if value < least:
                raise ConfigError(f"RolloutEvaluation {name}={value}: expected an integer >= {least}")
        self.episodes_per_task, self.every_n_epochs, self.tasks = episodes_per_task, every_n_epochs, tasks
        self.every_n_steps = every_n_steps
        self.num_envs, self.max_steps, self.seed = num_envs, max_steps, seed
        self.test_episodes_per_task = (
            episodes_per_task if test_episodes_per_task is None else test_episodes_per_task
        )
        if self.test_episodes_per_task and test_seed == seed:
            raise ConfigError(
                f"RolloutEvaluation test_seed={test_seed} equals seed: the test episodes would be the "
                "validation episodes that picked the checkpoint; give them another seed"
            )
        self.test_seed = test_seed
        self.video, self.agent_options, self.method = video, dict(agent_options or {}), method
        self.video_every_n_evals = max(1, video_every_n_evals)
        if video_episodes > num_envs:
            raise ConfigError(
                f"RolloutEvaluation video_episodes={video_episodes} exceeds num_envs={num_envs}: each "
                "environment records its first episode; raise num_envs or record fewer"
            )
        self.video_episodes = video_episodes
        self.envs = TaskEnvs(workers, renderable=video_episodes if video else 0)  # one pool for the run
        self.last_evaluated_step: int | None = None
        self.history: list[Evaluation] = []
        self.selected = SelectedCheckpoint()
        self.tests: list[Evaluation] = []  # the selected and the final checkpoint on test episodes
        self.provenance: dict[str, Any] = {}
        self.finished = False
        self._seconds = 0.0  # wall time of the last evaluation's rollouts (logged as eval/seconds)
        self._loaded: tuple[int, int] | None = None  # (epoch, step) of a checkpoint given to validate

    # --- settings the module's tasks decide, checked before training ---------------------------
    def on_fit_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._check_tasks(pl_module)
        self._record_provenance(trainer, pl_module)

    def on_validation_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn == "validate":
            self._check_tasks(pl_module)
            self._record_provenance(trainer, pl_module)

    def _record_provenance(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        readers = getattr(trainer.datamodule, "readers", None) or []
        known = {t.name: t for t in pl_module.eval_tasks}
        evaluation = {
            "episodes_per_task": self.episodes_per_task,
            "seed": self.seed,
            "test_episodes_per_task": self.test_episodes_per_task,
            "test_seed": self.test_seed if self.test_episodes_per_task else None,
            "max_steps": self.max_steps,
            "agent_options": dict(sorted(self.agent_options.items())),
            "envs": {t: known[t].env_args.get("env_name", t) for t in self._check_tasks(pl_module)},
        }
        pretrained = getattr(pl_module, "hparams", {}).get("pretrained")
        self.provenance = run_provenance([r.path for r in readers], pretrained, evaluation)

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
        self._finish(trainer, pl_module)

    def on_fit_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        # A run killed after its last checkpoint but before its end (the test episodes, results.json's
        # `finished`) resumes at max_steps, where Lightning skips the training loop, on_train_end
        # included (which would have set `finished`): its end is played here, on the device the
        # strategy's teardown took it off
        if self.history and not self.finished:
            device = pl_module.device
            pl_module.to(trainer.strategy.root_device)
            try:
                self._finish(trainer, pl_module)
            finally:
                pl_module.to(device)

    def _finish(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        """The end of training: the last evaluation, the test episodes, results.json finished."""
        self.finished = True  # results.json says so: `prise-report` and the study rely on it
        if self.last_evaluated_step != trainer.global_step:
            self.evaluate(trainer, pl_module)
        if self.test_episodes_per_task and self.history and not trainer.fast_dev_run:
            with RUN_CLOCK.measure("eval/other"):
                self._score_on_test(trainer, pl_module)
        if trainer.is_global_zero and self.history and not trainer.fast_dev_run:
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
            "selected": self.selected.state_dict(),
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.history = [Evaluation.from_dict(e) for e in state_dict.get("history", [])]
        self.last_evaluated_step = state_dict.get("last_evaluated_step")
        self.finished = bool(state_dict.get("finished", False))
        self.selected.load_state_dict(state_dict.get("selected", {}))

    # --- one evaluation -----------------------------------------------------------------------------
    def evaluate(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> Evaluation:
        """Roll out every task (this rank's share of the episodes), gather, log, write (rank 0)."""
        with RUN_CLOCK.measure("eval/other"):
            RUN_CLOCK.count("evaluations")
            return self._evaluate(trainer, pl_module)

    @torch.no_grad()
    def _evaluate(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> Evaluation:
        epoch, step = self._loaded or (trainer.current_epoch, trainer.global_step)
        label = f"eval step {step}"
        video = self.video and (len(self.history) + 1) % self.video_every_n_evals == 0
        tasks, videos = self._play(trainer, pl_module, label, self.episodes_per_task, self.seed, video)
        source = "fit" if trainer.state.fn == "fit" else "validate"  # `validate` is the only other caller
        result = Evaluation(epoch, step, tasks, source)
        self.last_evaluated_step = trainer.global_step
        self.history.append(result)
        if source == "fit":
            self.selected.offer(pl_module, epoch, step, result.mean_success)
        if trainer.is_global_zero:
            best = max(e.mean_success for e in self.history)
            print(evaluation_line(label, result.mean_success, len(tasks), self._seconds, best), flush=True)
        if trainer.is_global_zero and not trainer.fast_dev_run:  # a dry run checks the path, writes nothing
            self._write(trainer, result, videos)
        return result

    def _play(
        self,
        trainer: pl.Trainer,
        pl_module: pl.LightningModule,
        label: str,
        episodes_per_task: int,
        seed: int,
        video: bool,
    ) -> tuple[dict[str, TaskResult], dict[str, list[EpisodeResult]]]:
        """Roll out every task (this rank's share of ``episodes_per_task`` episodes of ``seed``)
        and gather the episodes of every rank: per-task results and rank 0's videos."""
        known = {t.name: t for t in pl_module.eval_tasks}
        names = self._check_tasks(pl_module)
        rank, world = trainer.global_rank, trainer.world_size
        was_training = pl_module.training
        # rollouts take a while and the training bar stands still: what runs, a bar of episodes (rank 0)
        mine = list(range(episodes_per_task))[rank::world]
        progress = RolloutProgress(label, len(names), episodes_per_task, len(mine), trainer.is_global_zero)
        pl_module.eval()
        try:
            # the policy acts at the precision it trains at (e.g. bf16 autocast under bf16-mixed)
            with trainer.precision_plugin.forward_context(), progress:
                rollouts = evaluate(
                    pl_module,
                    [known[t] for t in names],
                    mine,
                    seed,
                    self.envs,
                    self.num_envs,
                    self.max_steps,
                    self.agent_options,
                    video_episodes=self.video_episodes if video and rank == 0 else 0,
                    progress=progress,
                )
        except BaseException:
            self.envs.close()
            raise
        finally:
            pl_module.train(was_training)
        self._seconds = progress.seconds
        rows, plans = gather_episodes(rollouts.episodes, world), gather_plans(rollouts.plans, world)
        return {t: TaskResult.of(rows.get(t, []), plans.get(t)) for t in names}, rollouts.videos

    @torch.no_grad()
    def _score_on_test(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        """Score the final weights, then the selected ones, on the test episodes (``tests``). The
        selected weights are put back into the module only for their rollouts."""
        n, seed = self.test_episodes_per_task, self.test_seed
        epoch, step = trainer.current_epoch, trainer.global_step
        tasks, _ = self._play(trainer, pl_module, f"test step {step} (final)", n, seed, False)
        final = Evaluation(epoch, step, tasks, TEST_SOURCES["final"])
        chosen = self.selected
        if chosen.step == step or chosen.weights is None:
            # the final weights are the selected ones (or a run from before selection was kept):
            # the same weights play the same episodes, so their test result is the final one's
            same = chosen.step == step
            selected = Evaluation(epoch, step, tasks, TEST_SOURCES["selected"]) if same else None
        else:
            current = {k: v.detach().clone() for k, v in pl_module.state_dict().items()}
            pl_module.load_state_dict(chosen.weights)
            try:
                label = f"test step {chosen.step} (selected)"
                tasks, _ = self._play(trainer, pl_module, label, n, seed, False)
            finally:
                pl_module.load_state_dict(current)
            at = (int(chosen.epoch or 0), int(chosen.step or 0))
            selected = Evaluation(*at, tasks, TEST_SOURCES["selected"])
        self.tests = [e for e in (selected, final) if e is not None]
        if trainer.is_global_zero:
            for e in self.tests:
                which = e.source.removeprefix("test_")
                print(f"test ({which}, step {e.step}): mean success {e.mean_success:.3f}", flush=True)

    def _write(self, trainer: pl.Trainer, result: Evaluation, videos: dict[str, list[EpisodeResult]]) -> None:
        out = run_dir(trainer) / "eval"
        with RUN_CLOCK.measure("eval/video"):
            for task, episodes in videos.items():
                path = save_video(out / "videos" / f"{task}_step{result.step}.mp4", task, episodes)
                for logger in trainer.loggers:
                    if isinstance(logger, WandbLogger):
                        import wandb

                        logger.experiment.log(
                            {f"eval/video/{task}": wandb.Video(str(path), format="mp4")}, step=result.step
                        )
        self._write_results(trainer)
        metrics = {"eval/mean_success": result.mean_success, "eval/seconds": self._seconds}
        for task, r in result.tasks.items():
            metrics[f"eval/success/{task}"] = r.success_rate
            metrics[f"eval/length/{task}"] = r.mean_length
            if r.plans:  # a chunk planner's share of chunks decoded from malformed sequences
                metrics[f"eval/malformed/{task}"] = (r.malformed_plans or 0) / r.plans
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
            ours = ("fit", *TEST_SOURCES.values())  # remade by this fit; a `validate`'s are kept
            kept = [e for e in before.evaluations if e.source not in ours] if before else []
            evaluations = kept + list(self.history) + list(self.tests)
        else:
            evaluations = [*before.evaluations, self.history[-1]] if before else list(self.history)
        # a later `validate` (from a checkpoint saved before the end) must not unmark a finished run
        finished_before = bool(before and before.finished)
        tested: tuple[int | None, int | None] = (None, None)  # test episodes and seed
        if self.tests:
            tested = (self.test_episodes_per_task, self.test_seed)
        elif before and any(e.source in TEST_SOURCES.values() for e in evaluations):
            tested = (before.test_episodes_per_task, before.test_seed)
        ResultsFile(
            method=self.method or getattr(module, "method_name", type(module).__name__),
            seed=int(os.environ.get("PL_GLOBAL_SEED", -1)),
            episodes_per_task=self.episodes_per_task,
            eval_seed=self.seed,
            finished=self.finished or finished_before,
            evaluations=evaluations,
            test_episodes_per_task=tested[0],
            test_seed=tested[1],
            provenance=self.provenance or (before.provenance if before else {}),
            representation=dict(getattr(module, "representation_metrics", None) or {})
            or (before.representation if before else {}),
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
