"""One short few-shot run per method of the CPU study against its compute bound; prints JSON.

Each method runs as the CPU study runs it (``prise fit`` of its config from `SCALES["cpu"]`, its
overrides, the stage-I checkpoint where it starts from one) on one held-out task, with a shorter
budget: ``--steps`` training steps, an evaluation of ``--episodes`` episodes every ``--every``
steps. Its ``timing.json`` says where the wall time went; the bound is what the work the run did
costs when done bare:

    bound = env_steps / bare env steps per s   (the run's RolloutEvaluation pool: same task,
                                                environments and workers, zero actions;
                                                also given with random actions)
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
from prise.data.datamodule import DemoDataModule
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


def bare_rates(args: list[str], steps: int = 200, warmup: int = 20) -> tuple[float, float | None]:
    """Training steps per second of the run's own module and data with nothing else attached;
    and, for BC and ACT, whose loss needs no fit-time hook, of the plain PyTorch loop (``None``
    for others)."""
    cli = cli_main(args, run=False)
    cli.datamodule.setup("fit")
    timer = StepTimer(warmup)
    bare_trainer(warmup + steps, timer).fit(cli.model, datamodule=cli.datamodule)
    torch_rate = None
    if type(cli.model).__name__ in ("BCPolicy", "ActPolicy"):
        torch_rate = torch_loop_rate(cli.model, cli.datamodule.train_dataloader(), steps, warmup)
    return steps / timer.seconds, torch_rate


class _FixedAgent:
    """Random actions in [-1, 1] (``scale=1``) or zero actions (``scale=0``), costing nothing."""

    def __init__(self, action_dim: int, scale: float) -> None:
        self.rng, self.action_dim, self.scale = np.random.default_rng(0), action_dim, scale

    def reset(self, n: int) -> None: ...
    def restart(self, idx: list[int]) -> None: ...

    def act(self, obs: dict[str, np.ndarray], idx: list[int] | None = None) -> np.ndarray:
        n = len(next(iter(obs.values())))
        return (self.scale * self.rng.uniform(-1, 1, size=(n, self.action_dim))).astype(np.float32)


def bare_env_rate(task: EvalTask, num_envs: int, episodes: int, scale: float = 1.0) -> float:
    """Environment steps per second of the pool a RolloutEvaluation builds (its default workers),
    random (``scale=1``) or zero (``scale=0``) actions, the environments' own step limit;
    construction not counted (on hand-insert, 2026-12-17, zero and random actions both stepped
    at 400-405 steps/s)."""
    envs = TaskEnvs(None)
    try:
        pool, limit = envs.get(task, min(num_envs, episodes), 1000, record=False)
        plays = [Episode({"variation": i, "seed": i}) for i in range(episodes)]
        start = time.perf_counter()
        _, steps = play_all(pool, _FixedAgent(4, scale), plays, limit)
        return steps / (time.perf_counter() - start)
    finally:
        envs.close()


def _cell(
    timing: dict[str, Any], train_rate: float, torch_rate: float | None, env_rate: dict[str, float]
) -> dict[str, Any]:
    """One method's JSON: wall, bounds (with the pool's zero- and random-action rates), ratios,
    rates and phases."""
    counts, phases = timing["counts"], timing["phases"]
    train_s = counts["train_steps"] / train_rate
    bound = {k: counts.get("env_steps", 0) / rate + train_s for k, rate in env_rate.items()}
    return {
        "wall_s": round(timing["wall"], 1),
        "bound_s": round(bound["zero"], 1),
        "ratio": round(timing["wall"] / bound["zero"], 2),
        "bound_random_actions_s": round(bound["random"], 1),
        "ratio_random_actions": round(timing["wall"] / bound["random"], 2),
        "env_steps": counts.get("env_steps", 0),
        "train_steps": counts["train_steps"],
        "bare_train_steps_per_s": round(train_rate, 1),
        "torch_loop_train_steps_per_s": None if torch_rate is None else round(torch_rate, 1),
        "bare_env_steps_per_s": round(env_rate["zero"], 1),
        "bare_env_steps_per_s_random_actions": round(env_rate["random"], 1),
        "phases_s": {k: round(v, 1) for k, v in sorted(phases.items(), key=lambda kv: -kv[1])},
    }


# the table's phase columns: a name and the timing.json phases it sums
TABLE_PHASES = {
    "start-up": ("start-up", "fit start", "data/load", "data/relabel"),
    "training steps": ("training steps",),
    "eval sim": ("eval/simulation",),
    "eval policy": ("eval/policy",),
    "eval envs + video + other": ("eval/env construction", "eval/video", "eval/other"),
    "checkpoints + teardown": ("checkpoints", "teardown"),
}


def markdown_table(result: dict[str, Any]) -> str:
    """The docs table of a saved result: per method, wall, bounds, ratios and phases (s)."""
    head = ["method", "wall", "bound", "ratio", "bound (random actions)", "ratio", *TABLE_PHASES]
    head += ["env steps", "bare train steps/s", "plain PyTorch loop steps/s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, c in result["methods"].items():
        phases = [sum(c["phases_s"].get(p, 0.0) for p in ps) for ps in TABLE_PHASES.values()]
        torch_rate = c.get("torch_loop_train_steps_per_s")
        row = [name, f"{c['wall_s']:.0f}", f"{c['bound_s']:.0f}", f"**{c['ratio']:.2f}**"]
        row += [f"{c['bound_random_actions_s']:.0f}", f"{c['ratio_random_actions']:.2f}"]
        row += [f"{p:.1f}" for p in phases]
        row += [
            f"{c['env_steps']:,}",
            f"{c['bare_train_steps_per_s']:.1f}",
            "-" if torch_rate is None else f"{torch_rate:.1f}",
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--methods", nargs="+", default=[m.name for m in SCALES["cpu"].methods])
    parser.add_argument("--steps", type=int, default=600, help="training steps per run (default: 600)")
    parser.add_argument("--every", type=int, default=300, help="steps between evaluations (default: 300)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per evaluation (default: 10)")
    parser.add_argument("--keep", type=Path, help="keep the work folder here")
    parser.add_argument("--table", type=Path, help="print the markdown table of a saved result and stop")
    args = parser.parse_args()
    if args.table is not None:
        print(markdown_table(json.loads(args.table.read_text())), end="")
        return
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
    dm = DemoDataModule(data, [TASK], task_embedding="onehot")
    dm.setup("fit")
    (task,) = dm.eval_tasks()
    # the pool every method's evaluation builds (one task, 10 environments, default workers)
    env_rate = {"zero": bare_env_rate(task, 10, 20, 0.0), "random": bare_env_rate(task, 10, 20, 1.0)}
    for name in args.methods:
        fit = _method_args(name, data, stage1, work, args)
        _run([str(BIN / "prise"), "fit", *fit], ROOT)
        (timing_file,) = (work / name).glob("*/timing.json")
        timing = json.loads(timing_file.read_text())["total"]
        cells[name] = _cell(
            timing, *bare_rates([*fit, f"--trainer.default_root_dir={work / 'bare' / name}"]), env_rate
        )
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
