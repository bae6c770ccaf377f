"""Rollout throughput: a skill-token policy acting in MetaWorld vs the bare environments.

For 1 and 2 worker processes, in state and in pixel mode, prints JSON with
``policy_steps_per_s`` (SkillAgent over `run_episodes`, the RolloutEvaluation loop),
``bare_steps_per_s`` (the same loop and pool with random actions, same run) and ``ratio``
(target >= 0.8), each the best of ``--repeats`` alternating measurements. The pool holds ``--envs`` environments (RolloutEvaluation's default batch);
every environment plays two episodes of ``--steps`` steps, so resets inside the loop count too.
The policy is a freshly initialized PRISE network of the configs' sizes (its weights do not
change the cost).

    python bench/rollout.py [--steps 200] [--envs 10]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from prise.agents import SkillAgent
from prise.envs.env_pool import EnvPool
from prise.envs.episode_runner import Episode, run_episodes
from prise.envs.factory import ObservationSelector
from prise.envs.metaworld import MetaWorldEnv
from prise.lit.pretraining import PrisePretraining
from prise.lit.skill_policy import SkillPolicy
from prise.tokenizer import SkillTokenizer

TASK = "drawer-close-v3"
MODES: dict[str, dict[str, Any]] = {
    "state": {
        "obs_shapes": {"state": [39]},
        "model": {"encoders": {"state": "mlp"}, "latent_dim": 64, "depth": 2, "heads": 4},
    },
    "pixels": {
        "obs_shapes": {"corner_rgb": [84, 84, 3], "proprio": [8]},
        "model": {
            "encoders": {"corner_rgb": "drq", "proprio": "mlp"},
            "latent_dim": 256,
            "depth": 4,
            "heads": 8,
        },
    },
}


def policy_for(mode: str, folder: Path) -> SkillPolicy:
    spec = {"obs_shapes": MODES[mode]["obs_shapes"], "action_dim": 4, "task_emb_dim": 384, "history": 10, "future": 3,
            "tasks": [TASK]}  # fmt: skip
    stage1 = PrisePretraining(**MODES[mode]["model"], data_spec=spec)
    path = folder / f"{mode}.ckpt"
    torch.save({"hyper_parameters": dict(stage1.hparams), "state_dict": stage1.state_dict(),
                "skill_vocabulary": SkillTokenizer.codes_only(10).to_dict()}, path)  # fmt: skip
    return SkillPolicy(str(path), mode="multitask").eval()


def make(mode: str, seed: int) -> ObservationSelector:
    env = MetaWorldEnv(TASK, seed=seed, pixels=mode == "pixels")
    return ObservationSelector(env, {k: [k] for k in MODES[mode]["obs_shapes"]})


class RandomAgent:
    """Uniform random actions: the bare-environment baseline through the same loop."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def reset(self, n: int) -> None: ...
    def restart(self, idx: list[int]) -> None: ...

    def act(self, obs: dict[str, np.ndarray], idx: list[int] | None = None) -> np.ndarray:
        return self.rng.uniform(-1, 1, size=(len(next(iter(obs.values()))), 4)).astype(np.float32)


def run(pool: EnvPool, steps: int, agent: Any) -> float:
    plays = [Episode({"variation": i, "seed": i}) for i in range(2 * pool.size)]
    start = time.perf_counter()
    _, total = run_episodes(pool, agent, plays, steps)
    return total / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=200, help="steps per episode, state mode (<= 500)")
    parser.add_argument("--pixel-steps", type=int, default=50, help="steps per episode, pixel mode")
    parser.add_argument("--envs", type=int, default=20, help="environments in the pool")
    parser.add_argument("--repeats", type=int, default=2, help="measurements of each, best kept")
    args = parser.parse_args()
    result: dict[str, Any] = {"task": TASK, "cpu_count": os.cpu_count(), "envs": args.envs}
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        for mode in ("state", "pixels"):
            policy = policy_for(mode, Path(tmp))
            for workers in (1, 2):
                pool = EnvPool(args.envs, workers=workers)
                try:
                    pool.make([functools.partial(make, mode, s) for s in range(args.envs)])
                    steps = args.steps if mode == "state" else args.pixel_steps
                    agent = SkillAgent(policy, np.zeros(384, dtype=np.float32), history=10)
                    bare, with_policy = 0.0, 0.0
                    for _ in range(args.repeats):  # alternate, keep the best of each (noise)
                        bare = max(bare, run(pool, steps, RandomAgent()))
                        with_policy = max(with_policy, run(pool, steps, agent))
                finally:
                    pool.close()
                result[f"{mode}_{workers}_workers"] = {
                    "policy_steps_per_s": round(with_policy, 1),
                    "bare_steps_per_s": round(bare, 1),
                    "ratio": round(with_policy / bare, 3),
                }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
