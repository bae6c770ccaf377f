"""Rollout throughput: a skill-token policy acting in MetaWorld vs the bare environments.

For 1 and 2 worker processes, in state and in pixel mode, prints JSON with
``policy_steps_per_s`` (SkillAgent.act + EnvPool.step, the RolloutEvaluation loop),
``bare_steps_per_s`` (EnvPool.step with random actions, same run) and ``ratio`` (target >= 0.8).
The policy is a freshly initialized PRISE network of the configs' sizes (its weights do not
change the cost).

    python bench/rollout.py [--steps 200]
"""

from __future__ import annotations

import argparse
import functools
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from prise.agents import SkillAgent
from prise.envs.env_pool import EnvPool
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


def make(mode: str, seed: int) -> MetaWorldEnv:
    return MetaWorldEnv(TASK, seed=seed, pixels=mode == "pixels")


def run(pool: EnvPool, steps: int, agent: SkillAgent | None, keys: list[str]) -> float:
    n = pool.size
    obs = pool.reset([{"variation": i, "seed": i} for i in range(n)])
    if agent is not None:
        agent.reset(n)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        if agent is None:
            actions = rng.uniform(-1, 1, size=(n, 4)).astype(np.float32)
        else:
            actions = agent.act({k: np.stack([o[k] for o in obs]) for k in keys})
        obs = [o for o, _, _ in pool.step(actions, list(range(n)))]
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--steps", type=int, default=200, help="steps per environment and measurement (< 500)"
    )
    args = parser.parse_args()
    result: dict[str, Any] = {"task": TASK, "torch_threads": torch.get_num_threads()}
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        for mode in ("state", "pixels"):
            policy = policy_for(mode, Path(tmp))
            keys = list(MODES[mode]["obs_shapes"])
            for workers in (1, 2):
                pool = EnvPool(workers, workers=workers)
                try:
                    pool.make([functools.partial(make, mode, s) for s in range(workers)])
                    bare = run(pool, args.steps, None, keys)
                    pool.make([functools.partial(make, mode, s) for s in range(workers)])
                    agent = SkillAgent(policy, np.zeros(384, dtype=np.float32), history=10)
                    with_policy = run(pool, args.steps, agent, keys)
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
