"""`RolloutEvaluation`: success rates by rolling policies out in the environments the demos came from.

Every ``every_n_epochs`` training epochs, at the end of fit, and in ``prise validate``, it rolls
out ``episodes_per_task`` episodes per task (goal variations drawn from its own seed), batched
over ``num_envs`` environments in ``workers`` processes and split across DDP ranks; it logs
per-task and mean success and episode length, saves one video per task, and appends the
evaluation to ``<run dir>/eval/results.json``. Each task's environments are built once per
evaluation and reset for every episode (building one costs ~100 episode steps).
"""

from __future__ import annotations

import functools
import json
import os
import zlib
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
import torch.distributed as dist
from lightning.pytorch.loggers import WandbLogger
from torchmetrics.aggregation import MeanMetric

from prise.agents import ActionAgent, SkillAgent
from prise.atomic_write import write_text_atomic
from prise.callbacks.plots import line_plot, log_image
from prise.callbacks.run_folder import run_dir
from prise.data.metaworld_generator import task_seed
from prise.envs.env_pool import EnvPool
from prise.envs.episode_runner import Episode, run_episodes
from prise.envs.factory import make_selected_env

RESULTS_FILE = "results.json"


def save_gif(path: Path, frames: list[np.ndarray], fps: int = 20) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


class RolloutEvaluation(pl.Callback):
    """Evaluate a policy by rollouts, the paper's way (success rate per task, mean over tasks).

    Args:
        episodes_per_task: episodes per task and evaluation (split across DDP ranks).
        every_n_epochs: evaluate after every this many training epochs (0: only at the end).
        tasks: task names to evaluate (default: every task of the datamodule).
        num_envs: environments stepped together (the policy's batch; more amortizes its cost).
        workers: worker processes the environments are spread over (0: all in this process;
            default: one core left for the policy, ``cpu_count - 1``, at least 1).
        max_steps: episode step limit (default: the environment's own, 500 for MetaWorld).
        seed: seed of the evaluation goal variations (independent of the training seed).
        video: save one episode per task as a GIF (and log it to wandb when active).
        max_open_loop: skill policies play at most this many codes of a token before re-planning.
        method: the name written to results.json (default: the module's ``method_name``).
    """

    def __init__(
        self,
        episodes_per_task: int = 10,
        every_n_epochs: int = 1,
        tasks: list[str] | None = None,
        num_envs: int = 10,
        workers: int | None = None,
        max_steps: int | None = None,
        seed: int = 1000,
        video: bool = True,
        max_open_loop: int | None = None,
        method: str | None = None,
    ) -> None:
        self.episodes_per_task, self.every_n_epochs, self.tasks = episodes_per_task, every_n_epochs, tasks
        self.num_envs, self.workers, self.max_steps, self.seed = num_envs, workers, max_steps, seed
        self.video, self.max_open_loop, self.method = video, max_open_loop, method
        self.last_evaluated_step: int | None = None
        self.history: list[dict[str, Any]] = []
        self.finished = False
        # kept between evaluations (spawning workers and building envs costs seconds); the key
        # says which task's envs it holds
        self._pool: EnvPool | None = None
        self._pool_task: str | None = None
        self._limit = 0
        self._loaded: tuple[int, int] | None = None  # (epoch, step) of a checkpoint given to validate

    # --- hooks ----------------------------------------------------------------------------------
    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if self.every_n_epochs and (trainer.current_epoch + 1) % self.every_n_epochs == 0:
            self.evaluate(trainer, pl_module)

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self.finished = True  # results.json says so: `prise-report` and the study rely on it
        if self.last_evaluated_step != trainer.global_step:
            self.evaluate(trainer, pl_module)
        elif trainer.is_global_zero and self.history:
            self._write_summary(trainer)

    def on_validation_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn == "validate":
            self.evaluate(trainer, pl_module)

    def teardown(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        self.close()

    def on_exception(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, exception: BaseException
    ) -> None:
        self.close()

    def close(self) -> None:
        """Stop the environment workers (they are kept between evaluations)."""
        if self._pool is not None:
            self._pool.close()
        self._pool, self._pool_task = None, None

    def _pool_for(self, size: int) -> EnvPool:
        if self._pool is None or self._pool.size != size:
            self.close()
            workers = max(1, (os.cpu_count() or 2) - 1) if self.workers is None else self.workers
            self._pool = EnvPool(size, workers)
        return self._pool

    def on_load_checkpoint(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if trainer.state.fn != "fit":
            self._loaded = (int(checkpoint.get("epoch", 0)), int(checkpoint.get("global_step", 0)))

    def state_dict(self) -> dict[str, Any]:
        return {
            "history": self.history,
            "last_evaluated_step": self.last_evaluated_step,
            "finished": self.finished,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.history = state_dict.get("history", [])
        self.last_evaluated_step = state_dict.get("last_evaluated_step")
        self.finished = bool(state_dict.get("finished", False))

    # --- evaluation ---------------------------------------------------------------------------------
    def agent_for(self, pl_module: pl.LightningModule, task_emb: np.ndarray | None, history: int) -> Any:
        if hasattr(pl_module, "pick_tokens"):
            return SkillAgent(pl_module, task_emb, history, self.max_open_loop, pl_module.device)
        return ActionAgent(pl_module, task_emb, history, pl_module.device)

    @torch.no_grad()
    def evaluate(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> dict[str, Any]:
        """Roll out every task, gather across ranks, log, and (rank 0) write results.json."""
        dm = trainer.datamodule
        readers = {r.task: (i, r) for i, r in enumerate(dm.readers)}
        tasks = self.tasks or list(readers)
        unknown = [t for t in tasks if t not in readers]
        if unknown:
            raise ValueError(
                f"RolloutEvaluation tasks {unknown} are not in the datamodule's tasks {list(readers)}"
            )
        rank, world = trainer.global_rank, trainer.world_size
        was_training = pl_module.training
        pl_module.eval()
        episodes = list(range(self.episodes_per_task))[rank::world]
        try:
            # the policy acts at the precision it trains at (e.g. bf16 autocast under bf16-mixed)
            with trainer.precision_plugin.forward_context():
                local, frames = self._run_tasks(pl_module, dm, readers, tasks, episodes, rank)
        except BaseException:
            self.close()
            raise
        finally:
            pl_module.train(was_training)
        gathered = self._gather(local, world)
        result = self._summarize(trainer, gathered)
        self.last_evaluated_step = trainer.global_step
        if trainer.is_global_zero:
            self._write(trainer, result, frames)
        return result

    def _run_tasks(
        self, pl_module: pl.LightningModule, dm: Any, readers: dict[str, tuple[int, Any]],
        tasks: list[str], episodes: list[int], rank: int,
    ) -> tuple[dict[str, list[tuple[int, bool, int]]], dict[str, list[np.ndarray]]]:  # fmt: skip
        """This rank's ``episodes`` of every task: (episode, success, length) rows, and videos."""
        local: dict[str, list[tuple[int, bool, int]]] = {}
        frames: dict[str, list[np.ndarray]] = {}
        for task in tasks if episodes else []:
            task_id, reader = readers[task]
            agent = self.agent_for(pl_module, dm.task_emb[task_id], dm.history)
            pool = self._pool_for(max(1, min(self.num_envs, len(episodes))))
            local[task], video = self._run_task(
                pool, agent, task, reader, episodes, record=self.video and rank == 0
            )
            if video:
                frames[task] = video
        return local, frames

    def _run_task(
        self, pool: EnvPool, agent: Any, task: str, reader: Any, episodes: list[int], record: bool
    ) -> tuple[list[tuple[int, bool, int]], list[np.ndarray]]:
        """``episodes`` of one task; returns (episode, success, length) each and a video (of the first)."""
        if self._pool_task != task:  # the same envs serve every evaluation of a one-task run
            seed = task_seed(self.seed, task)  # one goal-variation set per task, whichever env plays
            factories = [
                functools.partial(make_selected_env, task, reader.env_args, seed, record and j == 0, reader.obs_keys)
                for j in range(pool.size)
            ]  # fmt: skip
            self._limit, self._pool_task = pool.make(factories), task
        limit = min(self._limit, self.max_steps or self._limit)
        plays = []
        for j, ep in enumerate(episodes):
            rng = np.random.default_rng([self.seed, zlib.crc32(task.encode()), ep])
            reset = {"variation": int(rng.integers(50)), "seed": int(rng.integers(2**31))}
            plays.append(Episode(reset, record=record and j == 0))
        results, _ = run_episodes(pool, agent, plays, limit)
        rows = [(ep, r.success, r.length) for ep, r in zip(episodes, results, strict=True)]
        return rows, results[0].frames if record else []

    @staticmethod
    def _gather(
        local: dict[str, list[tuple[int, bool, int]]], world: int
    ) -> dict[str, list[tuple[int, bool, int]]]:
        if world == 1 or not (dist.is_available() and dist.is_initialized()):
            return local
        parts: list[Any] = [None] * world
        dist.all_gather_object(parts, local)
        merged: dict[str, list[tuple[int, bool, int]]] = {}
        for part in parts:
            for task, rows in part.items():
                merged.setdefault(task, []).extend(rows)
        return {t: sorted(rows) for t, rows in merged.items()}

    def _summarize(self, trainer: pl.Trainer, rows: dict[str, Any]) -> dict[str, Any]:
        tasks = {}
        # every rank holds the gathered rows already, so the mean needs no sync (float64: 0.2 stays 0.2)
        mean = MeanMetric(sync_on_compute=False).set_dtype(torch.float64)
        for task, eps in rows.items():
            rate = float(np.mean([s for _, s, _ in eps])) if eps else 0.0
            tasks[task] = {
                "success_rate": rate,
                "episodes": len(eps),
                "successes": int(sum(s for _, s, _ in eps)),
                "mean_length": float(np.mean([n for _, _, n in eps])) if eps else 0.0,
            }
            mean.update(rate)
        return {
            # the checkpoint evaluated: in `validate` the loaded one (the trainer's counters are 0 there)
            "epoch": trainer.current_epoch if self._loaded is None else self._loaded[0],
            "step": trainer.global_step if self._loaded is None else self._loaded[1],
            "mean_success": float(mean.compute()) if tasks else 0.0,
            "tasks": tasks,
        }

    def _write(
        self, trainer: pl.Trainer, result: dict[str, Any], frames: dict[str, list[np.ndarray]]
    ) -> None:
        out = run_dir(trainer) / "eval"
        step = result["step"]
        for task, video in frames.items():
            path = save_gif(out / "videos" / f"{task}_step{step}.gif", video)
            for logger in trainer.loggers:
                if isinstance(logger, WandbLogger):
                    import wandb

                    logger.experiment.log(
                        {f"eval/video/{task}": wandb.Video(str(path), format="gif")}, step=step
                    )
        self.history.append(result)
        self._write_summary(trainer)
        metrics = {"eval/mean_success": result["mean_success"]}
        for task, r in result["tasks"].items():
            metrics[f"eval/success/{task}"] = r["success_rate"]
            metrics[f"eval/length/{task}"] = r["mean_length"]
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=step)
        self._plot(trainer, out)

    def _write_summary(self, trainer: pl.Trainer) -> None:
        module = trainer.lightning_module
        path = run_dir(trainer) / "eval" / RESULTS_FILE
        # a later `validate` (from a checkpoint saved before the end) must not unmark a finished run
        finished = self.finished or (path.is_file() and bool(json.loads(path.read_text()).get("finished")))
        summary = {
            "method": self.method or getattr(module, "method_name", type(module).__name__),
            "seed": int(os.environ.get("PL_GLOBAL_SEED", -1)),
            "tasks": sorted(self.history[-1]["tasks"]),
            "episodes_per_task": self.episodes_per_task,
            "eval_seed": self.seed,
            "finished": finished,  # training ran to its end (not killed or still running)
            "final_mean_success": self.history[-1]["mean_success"],
            "best_mean_success": max(h["mean_success"] for h in self.history),
            "evaluations": self.history,
        }
        write_text_atomic(path, json.dumps(summary, indent=2))

    def _plot(self, trainer: pl.Trainer, out: Path) -> None:
        """Success rate over training, mean and per task: ``plots/success_rate.png``, and to wandb."""
        steps = [h["step"] for h in self.history]
        series = {"mean": (steps, [h["mean_success"] for h in self.history])}
        for task in self.history[-1]["tasks"]:
            series[task] = (
                steps,
                [h["tasks"].get(task, {}).get("success_rate", np.nan) for h in self.history],
            )
        path = line_plot(out.parent / "plots" / "success_rate.png", series, "Rollout success rate",
                         "training step", "success rate")  # fmt: skip
        log_image(trainer, "plots/success_rate", path)
