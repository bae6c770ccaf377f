"""Our environments as Gymnasium environments: ``gymnasium.make`` builds every task we evaluate,
with the observation dict the data and policies use (``state``, ``proprio``, camera frames).

    import prise.envs.gymnasium_env  # registers the ids
    env = gymnasium.make("prise/reach-v3")                               # a MetaWorld task
    env = gymnasium.make("prise/MetaWorld-v0", task="reach-v3", obs="pixels", size=128)
    env = gymnasium.make("prise/LIBERO-v0", task="KITCHEN_SCENE3_turn_on_the_stove")

or in one line, ``gymnasium.make("prise.envs.gymnasium_env:prise/reach-v3")``. MetaWorld registers
its own ids (``Meta-World/MT1``) with its raw 39-d vector; these give our observation dict and the
goal variations and seeding our evaluations use. An episode terminates on success and is truncated
at the benchmark's step limit (MetaWorld 500, LIBERO 600), as our rollouts play it. Our own
evaluation pool (`EnvPool`) steps the wrappers directly, without this layer.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from prise.core.suites import MT50
from prise.envs.factory import make_env


def _space(value: np.ndarray) -> spaces.Box:
    if value.dtype == np.uint8:
        return spaces.Box(0, 255, value.shape, np.uint8)
    return spaces.Box(-np.inf, np.inf, value.shape, value.dtype)  # LIBERO's low-dim keys are float64


class PriseGymEnv(gymnasium.Env):
    """One task of a benchmark behind Gymnasium's API.

    Args:
        task: the task (a MetaWorld env name, ``reach-v3``; a LIBERO task name).
        benchmark: ``metaworld`` or ``libero``.
        obs: MetaWorld's observations, ``state`` or ``pixels`` (adds ``<camera>_rgb`` frames).
        camera: MetaWorld's camera for pixel observations and ``render()``.
        size: observation frames' height and width (default: MetaWorld 84, LIBERO 128, as our data).
        render_mode: ``rgb_array`` to allow ``render()`` (MetaWorld's at 128 px or ``size`` if
            larger, as our evaluation videos), or ``None``.
        seed: seeds the benchmark's goal variations (MetaWorld) as our evaluations do.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: str,
        benchmark: str = "metaworld",
        obs: str = "state",
        camera: str = "corner",
        size: int | None = None,
        render_mode: str | None = None,
        seed: int = 0,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: expected None or 'rgb_array'")
        self.task, self.render_mode = task, render_mode
        env_args: dict[str, Any] = {"type": benchmark, "env_name": task}
        if benchmark == "metaworld":
            kwargs = {"camera_name": camera, "width": size or 84}
            env_args |= {"generation": {"obs": obs}, "env_kwargs": kwargs}
        else:
            env_args |= {"env_kwargs": {"camera_heights": size or 128}}
        self._env = make_env(task, env_args, seed, render_mode == "rgb_array", None, None)
        self._limit = int(getattr(self._env, "max_path_length", 500))
        first = self._env.reset(variation=0, seed=seed)
        self.observation_space = spaces.Dict({k: _space(np.asarray(v)) for k, v in first.items()})
        self.action_space = spaces.Box(-1.0, 1.0, (4 if benchmark == "metaworld" else 7,), np.float32)
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A new episode; ``options={"variation": i}`` picks MetaWorld's goal variation."""
        super().reset(seed=seed)
        variation = (options or {}).get("variation")
        if variation is None:
            variation = int(self.np_random.integers(1 << 30))
        obs = self._env.reset(variation=int(variation), seed=seed)
        self._steps = 0
        return obs, {}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, success, info = self._env.step(np.asarray(action))
        self._steps += 1
        truncated = not success and self._steps >= self._limit
        return obs, float(reward), bool(success), truncated, {**info, "success": bool(success)}

    def render(self) -> np.ndarray | None:
        return self._env.render() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if getattr(self, "_env", None) is not None:
            self._env.close()
            self._env = None


def register_envs() -> None:
    """``prise/<task>`` for every MetaWorld task, ``prise/MetaWorld-v0`` and ``prise/LIBERO-v0``
    (with ``task=``). Idempotent."""
    entry = f"{__name__}:PriseGymEnv"
    ids = {f"prise/{task}": {"task": task} for task in MT50}
    ids["prise/MetaWorld-v0"] = {}
    ids["prise/LIBERO-v0"] = {"benchmark": "libero"}
    for env_id, kwargs in ids.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=entry, kwargs=kwargs)


register_envs()
