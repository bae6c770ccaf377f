"""`RolloutEvaluation`: success rates by rolling policies out in the environments the demos came from.

Every ``every_n_epochs`` training epochs, at the end of fit, and in ``prise validate``, it rolls
out ``episodes_per_task`` episodes per task (goal variations drawn from its own seed), batched
over ``num_envs`` environments (in worker processes unless ``in_process``) and split across DDP
ranks; it logs per-task and mean success and episode length, saves one video per task, and
appends the evaluation to ``<run dir>/eval/results.json``.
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
from torchmetrics.aggregation import MeanMetric

from prise.agents import ActionAgent, SkillAgent
from prise.atomic_write import write_text_atomic
from prise.callbacks.run_folder import run_dir
from prise.data.metaworld_generator import task_seed
from prise.envs.env_pool import EnvPool
from prise.envs.factory import make_env, select_obs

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
        num_envs: environments stepped together.
        in_process: keep the environments in this process instead of worker processes.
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
        num_envs: int = 2,
        in_process: bool = False,
        max_steps: int | None = None,
        seed: int = 1000,
        video: bool = True,
        max_open_loop: int | None = None,
        method: str | None = None,
    ) -> None:
        self.episodes_per_task, self.every_n_epochs, self.tasks = episodes_per_task, every_n_epochs, tasks
        self.num_envs, self.in_process, self.max_steps, self.seed = num_envs, in_process, max_steps, seed
        self.video, self.max_open_loop, self.method = video, max_open_loop, method
        self.last_evaluated_step: int | None = None
        self.history: list[dict[str, Any]] = []

    # --- hooks ----------------------------------------------------------------------------------
    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if self.every_n_epochs and (trainer.current_epoch + 1) % self.every_n_epochs == 0:
            self.evaluate(trainer, pl_module)

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if self.last_evaluated_step != trainer.global_step:
            self.evaluate(trainer, pl_module)

    def on_validation_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn == "validate":
            self.evaluate(trainer, pl_module)

    def state_dict(self) -> dict[str, Any]:
        return {"history": self.history, "last_evaluated_step": self.last_evaluated_step}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.history = state_dict.get("history", [])
        self.last_evaluated_step = state_dict.get("last_evaluated_step")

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
        pool = EnvPool(self.num_envs, 0 if self.in_process else self.num_envs)
        local: dict[str, list[tuple[int, bool, int]]] = {}
        frames: dict[str, list[np.ndarray]] = {}
        try:
            for task in tasks:
                task_id, reader = readers[task]
                episodes = list(range(self.episodes_per_task))[rank::world]
                agent = self.agent_for(pl_module, dm.task_emb[task_id], dm.history)
                local[task], video = self._run_task(
                    pool, agent, task, reader, episodes, record=self.video and rank == 0
                )
                if video:
                    frames[task] = video
        finally:
            pool.close()
            pl_module.train(was_training)
        gathered = self._gather(local, world)
        result = self._summarize(trainer, pl_module, gathered)
        self.last_evaluated_step = trainer.global_step
        if trainer.is_global_zero:
            self._write(trainer, result, frames)
        return result

    def _run_task(
        self, pool: EnvPool, agent: Any, task: str, reader: Any, episodes: list[int], record: bool
    ) -> tuple[list[tuple[int, bool, int]], list[np.ndarray]]:
        """Episodes of one task in rounds of ``num_envs``; returns (episode, success, length) and a video."""
        out: list[tuple[int, bool, int]] = []
        video: list[np.ndarray] = []
        seed = task_seed(self.seed, task)
        for start in range(0, len(episodes), pool.size):
            batch = episodes[start : start + pool.size]
            factories = [
                functools.partial(make_env, task, reader.env_args, seed + ep, record and start == 0 and j == 0)
                for j, ep in enumerate(batch)
            ]  # fmt: skip
            limit = pool.make(factories + factories[:1] * (pool.size - len(batch)))
            limit = min(limit, self.max_steps or limit)
            rngs = [np.random.default_rng([self.seed, zlib.crc32(task.encode()), ep]) for ep in batch]
            raw = pool.reset(
                [{"variation": int(r.integers(50)), "seed": int(r.integers(2**31))} for r in rngs]
            )
            agent.reset(len(batch))
            obs = [select_obs(o, reader.obs_keys) for o in raw]
            done, success, length = [False] * len(batch), [False] * len(batch), [limit] * len(batch)
            for t in range(limit):
                if record and start == 0 and not done[0]:
                    video.append(pool.render(0))
                actions = agent.act({k: np.stack([o[k] for o in obs]) for k in obs[0]})
                active = [i for i in range(len(batch)) if not done[i]]
                for i, (o, _, ok) in zip(active, pool.step(actions[active], active), strict=True):
                    obs[i] = select_obs(o, reader.obs_keys)
                    if ok:
                        done[i], success[i], length[i] = True, True, t + 1
                if all(done):
                    break
            out += [(ep, s, n) for ep, s, n in zip(batch, success, length, strict=True)]
        return out, video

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

    def _summarize(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, rows: dict[str, Any]
    ) -> dict[str, Any]:
        tasks, mean = {}, MeanMetric()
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
            "epoch": trainer.current_epoch,
            "step": trainer.global_step,  # the checkpoint step evaluated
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
                if type(logger).__name__ == "WandbLogger":
                    import wandb

                    logger.experiment.log(
                        {f"eval/video/{task}": wandb.Video(str(path), format="gif")}, step=step
                    )
        self.history.append(result)
        module = trainer.lightning_module
        summary = {
            "method": self.method or getattr(module, "method_name", type(module).__name__),
            "seed": int(os.environ.get("PL_GLOBAL_SEED", -1)),
            "episodes_per_task": self.episodes_per_task,
            "eval_seed": self.seed,
            "final_mean_success": result["mean_success"],
            "best_mean_success": max(h["mean_success"] for h in self.history),
            "evaluations": self.history,
        }
        write_text_atomic(out / RESULTS_FILE, json.dumps(summary, indent=2))
        metrics = {"eval/mean_success": result["mean_success"]}
        for task, r in result["tasks"].items():
            metrics[f"eval/success/{task}"] = r["success_rate"]
            metrics[f"eval/length/{task}"] = r["mean_length"]
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=step)
