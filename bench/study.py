"""One short few-shot run per method of the CPU study against its compute bound; prints JSON.

Each method runs as the CPU study runs it (``prise fit`` of its config from `SCALES["cpu"]`, its
overrides, the stage-I checkpoint where it starts from one) on one held-out task, with a shorter
budget: ``--steps`` training steps, an evaluation of ``--episodes`` episodes every ``--every``
steps. Its ``timing.json`` says where the wall time went; the bound is what the work the run did
costs when done bare:

    bound = env_steps / bare env steps per s   (the run's RolloutEvaluation pool: same task,
                                                environments and workers, random actions)
          + train_steps / bare train steps per s  (the same module and data, fit with no
                                                   callback, logger, checkpoint or progress bar)

and ``ratio = wall / bound`` (the issue's target: <= 1.5). The stage I is a small one made here
(3 pretraining tasks), so its own time is not a method's.

    python bench/study.py                     # ~12 min on 2 cores
    python bench/study.py --methods prise act --steps 300 --episodes 10
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from prise.cli.fit import cli_main
from prise.core.eval_task import EvalTask
from prise.envs.episode_runner import Episode, play_all
from prise.eval.rollouts import TaskEnvs
from prise.experiments.scales import SCALES
from step_timer import StepTimer, bare_trainer, torch_loop_rate

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TASK = "hand-insert-v3"  # a held-out task of the study
PRETRAIN = ["reach-v3", "push-v3", "drawer-close-v3"]


def _run(cmd: list[str], cwd: Path) -> None:
    env = os.environ | {"WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if done.returncode:
        raise SystemExit(f"{' '.join(cmd[:4])} ... failed:\n{done.stderr[-3000:]}")


def _stage1(data: Path, work: Path) -> Path:
    args = [
        "--config",
        str(ROOT / SCALES["cpu"].pretrain_config),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks=[{','.join(PRETRAIN)}]",
        "--trainer.max_epochs=null",
        "--trainer.max_steps=300",
        f"--trainer.default_root_dir={work / 'pretrain'}",
    ]
    _run([str(BIN / "prise"), "fit", *args], ROOT)
    (ckpt,) = (work / "pretrain").glob("*/checkpoints/prise_stage1.ckpt")
    return ckpt


def _method_args(name: str, data: Path, stage1: Path, work: Path, a: argparse.Namespace) -> list[str]:
    (method,) = [m for m in SCALES["cpu"].methods if m.name == name]
    return [
        "--config",
        str(ROOT / method.config),
        *method.overrides,
        *([f"--model.init_args.pretrained={stage1}"] if method.pretrained else []),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks=[{TASK}]",
        f"--trainer.max_steps={a.steps}",
        f"--checkpoint.every_n_train_steps={a.every}",
        f"--trainer.callbacks.init_args.every_n_steps={a.every}",
        f"--trainer.callbacks.init_args.episodes_per_task={a.episodes}",
        f"--trainer.default_root_dir={work / name}",
    ]


def bare_rates(args: list[str], steps: int = 200, warmup: int = 20) -> tuple[float, float, float | None]:
    """Training steps per second of the run's own module and data with nothing else attached, and
    environment steps per second of its evaluation's pool; and, for BC and ACT, whose loss needs
    no fit-time hook, training steps per second of the plain PyTorch loop (``None`` for others)."""
    cli = cli_main(args, run=False)
    cli.datamodule.setup("fit")
    env_rate = bare_env_rate(cli.datamodule.eval_tasks()[0], 10, 20)
    timer = StepTimer(warmup)
    bare_trainer(warmup + steps, timer).fit(cli.model, datamodule=cli.datamodule)
    torch_rate = None
    if type(cli.model).__name__ in ("BCPolicy", "ActPolicy"):
        torch_rate = torch_loop_rate(cli.model, cli.datamodule.train_dataloader(), steps, warmup)
    return steps / timer.seconds, env_rate, torch_rate


class _RandomAgent:
    def __init__(self, action_dim: int) -> None:
        self.rng, self.action_dim = np.random.default_rng(0), action_dim

    def reset(self, n: int) -> None: ...
    def restart(self, idx: list[int]) -> None: ...

    def act(self, obs: dict[str, np.ndarray], idx: list[int] | None = None) -> np.ndarray:
        n = len(next(iter(obs.values())))
        return self.rng.uniform(-1, 1, size=(n, self.action_dim)).astype(np.float32)


def bare_env_rate(task: EvalTask, num_envs: int, episodes: int) -> float:
    """Environment steps per second of the pool a RolloutEvaluation builds (its default workers),
    random actions, the environments' own step limit; construction not counted."""
    envs = TaskEnvs(None)
    try:
        pool, limit = envs.get(task, min(num_envs, episodes), 1000, record=False)
        plays = [Episode({"variation": i, "seed": i}) for i in range(episodes)]
        start = time.perf_counter()
        _, steps = play_all(pool, _RandomAgent(4), plays, limit)
        return steps / (time.perf_counter() - start)
    finally:
        envs.close()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--methods", nargs="+", default=[m.name for m in SCALES["cpu"].methods])
    parser.add_argument("--steps", type=int, default=600, help="training steps per run (default: 600)")
    parser.add_argument("--every", type=int, default=300, help="steps between evaluations (default: 300)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per evaluation (default: 10)")
    parser.add_argument("--keep", type=Path, help="keep the work folder here")
    args = parser.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="prise-bench-study-"))
    work.mkdir(parents=True, exist_ok=True)
    data = work / "data"
    gen = [
        str(BIN / "prise-data"),
        "metaworld",
        "--demos",
        "10",
        "--out",
        str(data),
        "--tasks",
        *PRETRAIN,
        TASK,
    ]
    _run(gen, ROOT)
    stage1 = _stage1(data, work)
    cells: dict[str, Any] = {}
    for name in args.methods:
        fit = _method_args(name, data, stage1, work, args)
        _run([str(BIN / "prise"), "fit", *fit], ROOT)
        (timing_file,) = (work / name).glob("*/timing.json")
        timing = json.loads(timing_file.read_text())["total"]
        counts, phases = timing["counts"], timing["phases"]
        train_rate, env_rate, torch_rate = bare_rates(
            [*fit, f"--trainer.default_root_dir={work / 'bare' / name}"]
        )
        bound = counts.get("env_steps", 0) / env_rate + counts["train_steps"] / train_rate
        cells[name] = {
            "wall_s": round(timing["wall"], 1),
            "bound_s": round(bound, 1),
            "ratio": round(timing["wall"] / bound, 2),
            "env_steps": counts.get("env_steps", 0),
            "train_steps": counts["train_steps"],
            "bare_train_steps_per_s": round(train_rate, 1),
            "bare_env_steps_per_s": round(env_rate, 1),
            "torch_loop_train_steps_per_s": None if torch_rate is None else round(torch_rate, 1),
            "phases_s": {k: round(v, 1) for k, v in sorted(phases.items(), key=lambda kv: -kv[1])},
        }
        print(f"{name}: {cells[name]['wall_s']} s, bound {cells[name]['bound_s']} s", file=sys.stderr)
    out = {
        "task": TASK,
        "steps": args.steps,
        "evaluations": args.steps // args.every,
        "episodes": args.episodes,
        "methods": cells,
    }
    print(json.dumps(out, indent=1))
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
