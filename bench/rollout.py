"""Rollout throughput: a skill-token policy acting in MetaWorld vs the bare environments.

For 1 and 2 worker processes, in state and in pixel mode, prints JSON with
``policy_steps_per_s`` (SkillAgent over `run_episodes`, the RolloutEvaluation loop),
``bare_steps_per_s`` (the same loop and pool with random actions, same run) and ``ratio``
(target >= 0.8), each the best of ``--repeats`` alternating measurements. The pool holds
``--envs`` environments; every environment plays two episodes of ``--steps`` steps, so resets
inside the loop count too. The policy is a freshly initialized PRISE network of the configs'
sizes, acting at the configs' precision (bf16 autocast for pixels, as RolloutEvaluation does
under bf16-mixed), seeded: its actions change what the physics costs, so an unseeded network
made runs incomparable.

Where the ratio comes from: ``cpu_ms_per_step`` is the CPU time per environment step of this
process (``loop``: the runner and the agent) and of the workers (``envs``), ``cores_busy`` the
cores they kept busy on average. When the
workers take every core, ``ratio ~ cpu_ratio * cores_busy.policy / cores_busy.bare`` with
``cpu_ratio`` the bare run's CPU per step over the policy run's: the policy's own compute then
caps the ratio however well it overlaps the simulation.

LIBERO cells (``--libero``, or ``--only-libero``): a LIBERO-90 task with two 128x128 cameras and a
policy of configs/libero sizes (ResNet-T + FiLM, bf16): ``make_s`` (building the pool),
``close_s`` (closing it), bare steps/s with one worker, the policy ratio with the default workers,
and the projected wall time of a LIBERO-90 evaluation (90 tasks x 20 episodes x up to 600 steps)
at 2 and 16 cores, assuming steps/s grow with workers (one core left for the policy).

    python bench/rollout.py [--steps 200] [--envs 20] [--modes state pixels] [--workers 1 2]
    python bench/rollout.py --only-libero [--libero-envs 4] [--libero-steps 40]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import torch

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import PrisePretraining
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.envs.env_pool import EnvPool, StepRequest
from prise.envs.episode_runner import Episode, run_episodes
from prise.envs.factory import ObservationSelector
from prise.envs.metaworld import MetaWorldEnv
from prise.policies.act.policy import ActPolicy
from prise.policies.prise.agent import SkillAgent
from prise.policies.prise.skill_policy import SkillPolicy

TASK = "drawer-close-v3"
MODES: dict[str, dict[str, Any]] = {
    "state": {  # precision: the configs' trainer precision, which RolloutEvaluation acts at
        "precision": "32-true",
        "obs_shapes": {"state": [39]},
        "model": {
            "encoders": {"state": "mlp"},
            "latent_dim": 64,
            "depth": 2,
            "heads": 4,
            "decoder_hidden": 128,
        },
    },
    "pixels": {
        "precision": "bf16-mixed",
        "obs_shapes": {"corner_rgb": [84, 84, 3], "proprio": [8]},
        "model": {
            "encoders": {"corner_rgb": "drq", "proprio": "mlp"},
            "latent_dim": 256,
            "depth": 4,
            "heads": 8,
            "decoder_hidden": 256,  # as when docs/PERFORMANCE.md was measured
        },
    },
}


def policy_for(mode: str, folder: Path) -> SkillPolicy:
    spec = {
        "obs_shapes": MODES[mode]["obs_shapes"],
        "action_dim": 4,
        "task_emb_dim": 384,
        "history": 10,
        "future": 3,
        "tasks": [TASK],
    }
    stage1 = PrisePretraining(NetworkSpec(**MODES[mode]["model"]), data_spec=spec)
    path = folder / f"{mode}.ckpt"
    torch.save(
        {
            "hyper_parameters": dict(stage1.hparams),
            "state_dict": stage1.state_dict(),
            "skill_vocabulary": SkillTokenizer.codes_only(10).to_dict(),
        },
        path,
    )
    return SkillPolicy(str(path), mode="multitask").eval()


def act_policy_for(mode: str) -> ActPolicy:
    """ACT as in configs/metaworld/act_state.yaml (k = 10, temporal ensembling: a query every step)."""
    spec = {
        "obs_shapes": MODES[mode]["obs_shapes"],
        "action_dim": 4,
        "task_emb_dim": 384,
        "history": 10,
        "future": 9,
        "tasks": [TASK],
    }
    return ActPolicy(
        network=NetworkSpec(**MODES[mode]["model"]),
        chunk_size=10,
        hidden_dim=64,
        encoder_layers=2,
        heads=4,
        data_spec=spec,
    ).eval()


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


@dataclass
class Measurement:
    """One run of the loop: environment steps per second; CPU ms per step of this process (the
    loop and the agent) and of the env workers; cores kept busy."""

    steps_per_s: float = 0.0
    loop_cpu_ms: float = 0.0
    env_cpu_ms: float = 0.0
    cores_busy: float = 0.0

    @property
    def cpu_ms(self) -> float:
        return self.loop_cpu_ms + self.env_cpu_ms


def run(pool: EnvPool, steps: int, agent: Any, episodes_per_env: int = 2) -> Measurement:
    plays = [Episode({"variation": i, "seed": i}) for i in range(episodes_per_env * pool.size)]
    procs = [psutil.Process()] + [psutil.Process(p.pid) for p in pool.procs]
    cpu0 = np.array([sum(p.cpu_times()[:2]) for p in procs])
    start = time.perf_counter()
    _, total = run_episodes(pool, agent, plays, steps)
    wall = time.perf_counter() - start
    cpu = np.array([sum(p.cpu_times()[:2]) for p in procs]) - cpu0
    return Measurement(total / wall, 1e3 * cpu[0] / total, 1e3 * cpu[1:].sum() / total, cpu.sum() / wall)


def best(a: Measurement, b: Measurement) -> Measurement:
    return a if a.steps_per_s >= b.steps_per_s else b


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=200, help="steps per episode, state mode (<= 500)")
    parser.add_argument("--pixel-steps", type=int, default=50, help="steps per episode, pixel mode")
    parser.add_argument("--envs", type=int, default=20, help="environments in the pool")
    parser.add_argument("--repeats", type=int, default=2, help="measurements of each, best kept")
    parser.add_argument(
        "--modes", nargs="+", default=list(MODES), choices=list(MODES), help="observation modes"
    )
    parser.add_argument("--workers", nargs="+", type=int, default=[1, 2], help="worker counts to measure")
    parser.add_argument("--no-act", action="store_true", help="skip the ACT cell (state, default workers)")
    parser.add_argument("--libero", action="store_true", help="also measure the LIBERO cells")
    parser.add_argument("--only-libero", action="store_true", help="measure only the LIBERO cells")
    parser.add_argument("--libero-envs", type=int, default=4, help="LIBERO environments in the pool")
    parser.add_argument("--libero-steps", type=int, default=40, help="steps per LIBERO episode")
    args = parser.parse_args()
    if args.only_libero:
        print(json.dumps(libero_cells(args.libero_envs, args.libero_steps, args.repeats), indent=2))
        return
    result: dict[str, Any] = {"task": TASK, "cpu_count": os.cpu_count(), "envs": args.envs}
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        for mode in args.modes:
            torch.manual_seed(0)
            policy = policy_for(mode, Path(tmp))
            bf16 = MODES[mode]["precision"] == "bf16-mixed"
            for workers in args.workers:
                pool = EnvPool(args.envs, workers=workers)
                try:
                    pool.make([functools.partial(make, mode, s) for s in range(args.envs)])
                    steps = args.steps if mode == "state" else args.pixel_steps
                    agent = SkillAgent(policy, np.zeros(384, dtype=np.float32), history=10)
                    bare, with_policy = Measurement(), Measurement()
                    for _ in range(args.repeats):  # alternate, keep the best of each (noise)
                        bare = best(bare, run(pool, steps, RandomAgent()))
                        with torch.autocast("cpu", torch.bfloat16, enabled=bf16):
                            with_policy = best(with_policy, run(pool, steps, agent))
                finally:
                    pool.close()
                result[f"{mode}_{workers}_workers"] = {
                    "precision": MODES[mode]["precision"],
                    "policy_steps_per_s": round(with_policy.steps_per_s, 1),
                    "bare_steps_per_s": round(bare.steps_per_s, 1),
                    "ratio": round(with_policy.steps_per_s / bare.steps_per_s, 3),
                    "cpu_ms_per_step": {
                        name: {"loop": round(m.loop_cpu_ms, 3), "envs": round(m.env_cpu_ms, 3)}
                        for name, m in (("bare", bare), ("policy", with_policy))
                    },
                    "cpu_ratio": round(bare.cpu_ms / with_policy.cpu_ms, 3),
                    "cores_busy": {
                        "bare": round(bare.cores_busy, 2),
                        "policy": round(with_policy.cores_busy, 2),
                    },
                }
        if "state" in args.modes and not args.no_act:
            result["act_state_default_workers"] = act_cell(args.envs, args.steps, args.repeats)
    if args.libero:
        result["libero"] = libero_cells(args.libero_envs, args.libero_steps, args.repeats)
    print(json.dumps(result, indent=2))


def act_cell(envs: int, steps: int, repeats: int) -> dict[str, Any]:
    """ACT's ChunkAgent (temporal ensembling) vs random actions, state mode, RolloutEvaluation's
    default workers (cpu_count - 1, at least 1)."""
    torch.manual_seed(0)
    policy, workers = act_policy_for("state"), max(1, (os.cpu_count() or 2) - 1)
    pool = EnvPool(envs, workers=workers)
    try:
        pool.make([functools.partial(make, "state", s) for s in range(envs)])
        bare, with_policy = Measurement(), Measurement()
        for _ in range(repeats):
            bare = best(bare, run(pool, steps, RandomAgent()))
            with_policy = best(
                with_policy, run(pool, steps, policy.make_agent(np.zeros(384, dtype=np.float32)))
            )
    finally:
        pool.close()
    return {
        "workers": workers,
        "policy_steps_per_s": round(with_policy.steps_per_s, 1),
        "bare_steps_per_s": round(bare.steps_per_s, 1),
        "ratio": round(with_policy.steps_per_s / bare.steps_per_s, 3),
    }


LIBERO_TASK = "KITCHEN_SCENE3_turn_on_the_stove"
LIBERO_KEYS = {
    "agentview_rgb": ["agentview_rgb"],
    "eye_in_hand_rgb": ["eye_in_hand_rgb"],
    "proprio": ["gripper_states", "joint_states"],
}


def make_libero(seed: int) -> ObservationSelector:
    from prise.envs.factory import make_selected_env

    return make_selected_env(LIBERO_TASK, {}, seed, False, LIBERO_KEYS, max_steps=600)


def libero_policy(folder: Path) -> SkillPolicy:
    """A PRISE policy of configs/libero/libero90_pretrain.yaml's sizes, freshly initialized."""
    spec = {
        "obs_shapes": {"agentview_rgb": [128, 128, 3], "eye_in_hand_rgb": [128, 128, 3], "proprio": [9]},
        "action_dim": 7,
        "task_emb_dim": 384,
        "history": 10,
        "future": 3,
        "tasks": [LIBERO_TASK],
    }
    net = NetworkSpec(
        encoders={"agentview_rgb": "resnet_film", "eye_in_hand_rgb": "resnet_film", "proprio": "linear"},
        latent_dim=64,
        depth=4,
        heads=8,
        decoder="gmm",
        decoder_hidden=1024,
        gmm_modes=5,
    )
    stage1 = PrisePretraining(net, data_spec=spec)
    path = folder / "libero.ckpt"
    torch.save(
        {
            "hyper_parameters": dict(stage1.hparams),
            "state_dict": stage1.state_dict(),
            "skill_vocabulary": SkillTokenizer.codes_only(10).to_dict(),
        },
        path,
    )
    return SkillPolicy(str(path), mode="multitask").eval()


class RandomLiberoAgent(RandomAgent):
    def act(self, obs: dict[str, np.ndarray], idx: list[int] | None = None) -> np.ndarray:
        return self.rng.uniform(-1, 1, size=(len(next(iter(obs.values()))), 7)).astype(np.float32)


def bare_libero_steps(pool: EnvPool, steps: int) -> tuple[float, float]:
    """(reset seconds per environment, steps/s of random actions without resets) of a pool."""
    start = time.perf_counter()
    pool.reset([{"variation": i, "seed": i} for i in range(pool.size)])
    reset_s = (
        (time.perf_counter() - start) * max(1, pool.workers) / pool.size
    )  # a worker resets its envs in turn
    rng, idx = np.random.default_rng(0), list(range(pool.size))
    start = time.perf_counter()
    for _ in range(steps):
        pool.step_async([StepRequest(a) for a in rng.uniform(-1, 1, (pool.size, 7)).astype(np.float32)], idx)
        pool.step_wait()
    return reset_s, steps * pool.size / (time.perf_counter() - start)


def libero_cells(envs: int, steps: int, repeats: int) -> dict[str, Any]:
    """LIBERO: the pool's build and close times, reset time per environment, bare steps/s per
    worker, the policy-in-the-loop ratio with the default workers (`run_episodes`, one episode
    per environment, its reset included, policy vs random actions), and the projected LIBERO-90
    evaluation wall time."""
    out: dict[str, Any] = {
        "task": LIBERO_TASK,
        "cameras": "2 x 128x128",
        "envs": envs,
        "steps_per_episode": steps,
    }
    default = max(1, (os.cpu_count() or 2) - 1)
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad():
        torch.manual_seed(0)
        policy = libero_policy(Path(tmp))
        for workers in sorted({1, default}):
            start = time.perf_counter()
            pool = EnvPool(envs, workers=workers)
            try:
                pool.make([functools.partial(make_libero, s) for s in range(envs)])
                make_s = time.perf_counter() - start
                reset_s, bare_steps = bare_libero_steps(pool, steps)
                cell: dict[str, Any] = {
                    "make_s": round(make_s, 1),
                    "reset_s_per_env": round(reset_s, 2),
                    "bare_steps_per_s": round(bare_steps, 2),
                }
                if workers == default:
                    bare, with_policy = Measurement(), Measurement()
                    for _ in range(repeats):
                        bare = best(bare, run(pool, steps, RandomLiberoAgent(), episodes_per_env=1))
                        agent = SkillAgent(policy, np.zeros(384, dtype=np.float32), history=10)
                        with torch.autocast("cpu", torch.bfloat16):
                            with_policy = best(with_policy, run(pool, steps, agent, episodes_per_env=1))
                    cell |= {
                        "loop_bare_steps_per_s": round(bare.steps_per_s, 2),
                        "loop_policy_steps_per_s": round(with_policy.steps_per_s, 2),
                        "ratio": round(with_policy.steps_per_s / bare.steps_per_s, 3),
                    }
            finally:
                start = time.perf_counter()
                pool.close()
                cell["close_s"] = round(time.perf_counter() - start, 2)
            out[f"{workers}_workers"] = cell
    one, ratio = out["1_workers"], out[f"{default}_workers"]["ratio"]
    episode_s = one["reset_s_per_env"] + 600 / one["bare_steps_per_s"]  # one worker, one env at a time
    out["projected_libero90_eval_h"] = {  # upper bound: every episode runs to the 600-step limit
        f"{cores}_cores": round(90 * 20 * episode_s / max(1, cores - 1) / ratio / 3600, 1)
        for cores in (2, 16)
    }
    return out


if __name__ == "__main__":
    main()
