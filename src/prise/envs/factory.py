"""Environments recreated from a demo file's ``env_args``, yielding the model's observation keys."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def select_obs(obs: Mapping[str, np.ndarray], obs_keys: Mapping[str, Sequence[str]]) -> dict[str, np.ndarray]:
    """Choose, rename and concatenate environment observation keys exactly as `DemoReader` does for
    the files (model key -> file keys; several low-dim keys are concatenated in order)."""
    out = {}
    for name, sources in obs_keys.items():
        if len(sources) == 1:
            out[name] = obs[sources[0]]
        else:
            out[name] = np.concatenate([np.asarray(obs[s], dtype=np.float32).reshape(-1) for s in sources])
    return out


def make_env(task: str, env_args: Mapping[str, Any], seed: int, renderable: bool = False) -> Any:
    """The environment a demo file was recorded in, with an evaluation seed of its own.

    MetaWorld files carry ``type: metaworld`` (our generator); LIBERO files carry LIBERO's own
    env_args and are recognized by the task name.
    """
    if env_args.get("type") == "metaworld":
        from prise.envs.metaworld import MetaWorldEnv

        gen = env_args.get("generation", {})
        kw = env_args.get("env_kwargs", {})
        return MetaWorldEnv(
            env_args.get("env_name", task),
            seed=seed,
            pixels=gen.get("obs") == "pixels",
            camera=kw.get("camera_name", "corner"),
            size=int(kw.get("width", 84)),
            fast_render=bool(gen.get("fast_render", True)),
            renderable=renderable,
        )
    from prise.envs.libero import LiberoEnv, find_task

    try:
        find_task(task)
    except (ImportError, ValueError) as err:
        raise NotImplementedError(f"{task}: no rollout environment for these env_args ({err})") from err
    size = int(env_args.get("env_kwargs", {}).get("camera_heights", 128))
    return LiberoEnv(task, seed=seed, size=size)
