"""Scripted MetaWorld demonstrations, written as LIBERO-layout HDF5 files (one per task).

Each episode runs MetaWorld's scripted policy for the task (``metaworld.policies.ENV_POLICY_MAP``)
on a goal variation of ``MT1(task)``, optionally with Gaussian action noise, and stops at the first
success. Failed episodes are dropped and counted. Every task's RNG derives from ``(seed, task)``
alone, so the data does not depend on the number of worker processes.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from prise.core.atomic_write import remove_stale_temp_files
from prise.core.image_convention import UPRIGHT
from prise.core.seeding import task_seed
from prise.core.suites import DEMO_SUFFIX
from prise.data.demo_file import read_generation_settings
from prise.data.demo_file_writer import DemoFileWriter, EpisodeRecord


@dataclass(frozen=True)
class GenerationConfig:
    """Everything that defines a generated dataset; stored in each file's ``env_args``."""

    demos: int = 100
    obs: str = "state"  # "state" or "pixels"
    camera: str = "corner"
    size: int = 84
    seed: int = 0
    noise: float = 0.0
    max_steps: int = 500
    fast_render: bool = True
    # Of images: uncompressed frames load training windows about twice as fast as lzf.
    compression: str = "none"

    def __post_init__(self) -> None:
        if self.obs not in ("state", "pixels"):
            raise ValueError(f"--obs must be 'state' or 'pixels', got {self.obs!r}")
        if self.demos < 1:
            raise ValueError(f"--demos must be >= 1, got {self.demos}")
        if not 1 <= self.max_steps <= 500:
            raise ValueError(
                f"--max-steps must be in [1, 500] (MetaWorld's path limit), got {self.max_steps}"
            )
        if self.compression not in ("gzip", "lzf", "none"):
            raise ValueError(f"--compression must be gzip, lzf or none, got {self.compression!r}")
        if self.noise < 0:
            raise ValueError(f"--noise is a standard deviation and must be >= 0, got {self.noise}")


@dataclass
class TaskResult:
    """Outcome of one task: where it went, how many demos succeeded or failed, or that it was skipped."""

    task: str
    path: str
    successes: int
    failures: int
    steps: int
    skipped: bool = False


ProgressFn = Callable[[str, int], None]  # (task, episodes finished so far)


def output_path(out_dir: str | Path, task: str) -> Path:
    return Path(out_dir) / f"{task}{DEMO_SUFFIX}"


def is_complete(path: Path, cfg: GenerationConfig) -> bool:
    """A file counts as done when it holds at least the requested demos, made with the same settings."""
    recorded = read_generation_settings(path)
    if recorded is None:
        return False
    num, generation = recorded
    want = {k: v for k, v in asdict(cfg).items() if k not in ("demos", "compression")}
    return num >= cfg.demos and {k: generation.get(k) for k in want} == want


class ExistingDataError(RuntimeError):
    """A demo file is in the way: made with other settings, or not ours to read; the message names
    the file and the settings that differ."""


def check_replaceable(path: Path, cfg: GenerationConfig, meanwhile: bool = False) -> None:
    """Refuse to replace a file made with other settings (or unreadable): it is someone's data.
    ``meanwhile``: the check at the rename, of a file another process wrote during this one's run."""
    when = " (written by another process while this one generated; this one's demos are dropped)"
    when = when if meanwhile else ""
    if not path.exists():
        return
    recorded = read_generation_settings(path)
    if recorded is None:
        raise ExistingDataError(
            f"{path}: exists but is not a generated demo file this can read{when}; refusing to replace "
            "it (move it away, or pass --overwrite)"
        )
    _, have = recorded
    want = {k: v for k, v in asdict(cfg).items() if k not in ("demos", "compression")}
    diff = {k: (have.get(k), v) for k, v in want.items() if have.get(k) != v}
    if diff:
        said = ", ".join(f"{k}: file {a!r}, asked {b!r}" for k, (a, b) in diff.items())
        raise ExistingDataError(
            f"{path}: made with other settings ({said}){when}; refusing to replace it "
            "(use another --out, or pass --overwrite)"
        )


def generate_task(
    task: str,
    out_dir: str | Path,
    cfg: GenerationConfig,
    progress: ProgressFn | None = None,
    overwrite: bool = False,
) -> TaskResult:
    """Generate ``cfg.demos`` successful demos of ``task`` into ``out_dir/{task}_demo.hdf5``."""
    import warnings

    from metaworld.policies import ENV_POLICY_MAP

    from prise.envs.metaworld import MetaWorldEnv, instruction_for

    path = output_path(out_dir, task)
    if is_complete(path, cfg):
        return TaskResult(task, str(path), cfg.demos, 0, 0, skipped=True)
    if not overwrite:
        check_replaceable(path, cfg)
    seed = task_seed(cfg.seed, task)
    rng = np.random.default_rng(seed)
    env = MetaWorldEnv(
        task,
        seed=seed,
        pixels=cfg.obs == "pixels",
        camera=cfg.camera,
        size=cfg.size,
        fast_render=cfg.fast_render,
    )
    policy = ENV_POLICY_MAP[task]()
    # The scripted policies' gains exceed [-1, 1] by design; actions are clipped below.
    warnings.filterwarnings("ignore", message="Constant\\(s\\) may be too high")
    problem_info = {
        "task": task,
        "problem_name": task,
        "domain_name": "metaworld",
        "language_instruction": instruction_for(task),
    }
    import metaworld

    env_args = {
        "type": "metaworld",
        "env_name": task,
        "benchmark": "MT1",
        "metaworld_version": getattr(metaworld, "__version__", "3"),
        "env_kwargs": {"camera_name": cfg.camera, "width": cfg.size, "height": cfg.size, "seed": seed},
        "generation": {k: v for k, v in asdict(cfg).items() if k not in ("demos", "compression")},
    }
    successes = failures = steps_total = 0
    max_attempts = 3 * cfg.demos + 20
    try:
        image_compression = None if cfg.compression == "none" else cfg.compression
        # another generator may write this file meanwhile: checked again at the rename, under its lock
        recheck = None if overwrite else (lambda existing: check_replaceable(existing, cfg, meanwhile=True))
        with DemoFileWriter(
            path, problem_info, env_args, UPRIGHT, image_compression=image_compression, before_replace=recheck
        ) as writer:
            while successes < cfg.demos and successes + failures < max_attempts:
                episode = _rollout(env, policy, rng, cfg)
                if episode is None:
                    failures += 1
                else:
                    writer.add(episode)
                    successes += 1
                    steps_total += len(episode.actions)
                if progress is not None:
                    progress(task, successes + failures)
            if successes < cfg.demos:
                raise RuntimeError(
                    f"{task}: only {successes} of {cfg.demos} demos succeeded in {max_attempts} attempts "
                    f"(noise={cfg.noise}, max_steps={cfg.max_steps}); lower --noise or raise --max-steps"
                )
    finally:
        env.close()
    return TaskResult(task, str(path), successes, failures, steps_total)


def _rollout(env: Any, policy: Any, rng: np.random.Generator, cfg: GenerationConfig) -> EpisodeRecord | None:
    """One scripted episode; ``None`` if it did not succeed within ``cfg.max_steps``."""
    variation, reset_seed = int(rng.integers(len(env.variations))), int(rng.integers(2**31))
    obs = env.reset(variation=variation, seed=reset_seed)
    frames: dict[str, list[np.ndarray]] = {k: [] for k in obs}
    actions, rewards = [], []
    for _ in range(cfg.max_steps):
        action = np.asarray(policy.get_action(obs["state"]), dtype=np.float64)
        if cfg.noise > 0:
            action = action + rng.normal(0.0, cfg.noise, size=action.shape)
        action = np.clip(action, -1.0, 1.0).astype(np.float32)
        for k, v in obs.items():
            frames[k].append(v)
        actions.append(action)
        obs, reward, success, _ = env.step(action)
        rewards.append(reward)
        if success:
            n = len(actions)
            dones = np.zeros(n, dtype=np.uint8)
            dones[-1] = 1
            return EpisodeRecord(
                actions=np.stack(actions),
                obs={k: np.stack(v) for k, v in frames.items()},
                rewards=np.asarray(rewards, dtype=np.float32),
                dones=dones,
                attrs={"variation": variation, "reset_seed": reset_seed},
            )
    return None


def _worker(args: tuple[str, str, GenerationConfig, Any, bool]) -> TaskResult:
    task, out_dir, cfg, queue, overwrite = args
    return generate_task(task, out_dir, cfg, progress=lambda t, n: queue.put((t, n)), overwrite=overwrite)


def generate(
    tasks: Sequence[str],
    out_dir: str | Path,
    cfg: GenerationConfig,
    workers: int = 1,
    progress: ProgressFn | None = None,
    overwrite: bool = False,
) -> list[TaskResult]:
    """Generate every task, in this process (``workers=1``) or in ``workers`` spawned processes.

    A complete file made with the same settings is skipped; one made with other settings (or
    unreadable) stops the run before anything is written, unless ``overwrite``."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    remove_stale_temp_files(out_dir)
    if not overwrite:
        for t in tasks:
            path = output_path(out_dir, t)
            if not is_complete(path, cfg):
                check_replaceable(path, cfg)
    if workers <= 1 or len(tasks) <= 1:
        return [generate_task(t, out_dir, cfg, progress, overwrite) for t in tasks]
    # spawn: a forked child would inherit the parent's GL and MuJoCo state.
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        queue = manager.Queue()
        with ctx.Pool(min(workers, len(tasks))) as pool:
            pending = pool.map_async(
                _worker, [(t, str(out_dir), cfg, queue, overwrite) for t in tasks], chunksize=1
            )
            while not pending.ready() or not queue.empty():
                try:
                    task, n = queue.get(timeout=0.2)
                except Exception:  # queue.Empty through the manager proxy
                    continue
                if progress is not None:
                    progress(task, n)
            return pending.get()
