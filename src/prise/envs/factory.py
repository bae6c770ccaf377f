"""Environments recreated from a demo file's ``env_args``, yielding the model's observation keys."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from prise.core.benchmark import benchmark_of
from prise.core.config_error import ConfigError
from prise.core.derived_obs import stored_key
from prise.core.obs_keys import select_obs


class ObservationSelector:
    """An environment whose observations carry exactly a model's keys (see `select_obs`).

    Args:
        env: an environment with ``reset``, ``step``, ``render``, ``close`` and ``max_path_length``.
        obs_keys: model key -> environment keys, as in the demo reader's config.
    """

    def __init__(self, env: Any, obs_keys: Mapping[str, Sequence[str]]) -> None:
        self.env, self.obs_keys = env, obs_keys
        self.max_path_length = env.max_path_length

    def reset(self, **kwargs: Any) -> dict[str, np.ndarray]:
        return select_obs(self.env.reset(**kwargs), self.obs_keys)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, dict[str, Any]]:
        obs, reward, success, info = self.env.step(action)
        return select_obs(obs, self.obs_keys), reward, success, info

    def render(self) -> np.ndarray:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def make_selected_env(
    task: str,
    env_args: Mapping[str, Any],
    seed: int,
    renderable: bool,
    obs_keys: Mapping[str, Sequence[str]],
    max_steps: int | None = None,
) -> ObservationSelector:
    """`make_env`, yielding the model's observation keys (built inside a rollout worker); a LIBERO
    env renders only the cameras those keys read (and agentview for a video)."""
    needed = {
        stored_key(k) for keys in obs_keys.values() for k in ([keys] if isinstance(keys, str) else keys)
    }
    env = make_env(task, env_args, seed, renderable, max_steps, needed)
    return ObservationSelector(env, obs_keys)


METAWORLD_PATH_LENGTH = 500  # MetaWorld refuses steps past it
METAWORLD_VIDEO_SIZE = 128  # the least size of MetaWorld videos (pixel observations keep theirs)


def check_step_limit(task: str, env_args: Mapping[str, Any], max_steps: int | None) -> None:
    """Refuse an episode step limit the task's benchmark cannot play (MetaWorld stops at 500;
    LIBERO's can be raised), before any environment is built."""
    if max_steps is not None and max_steps < 1:
        raise ConfigError(f"max_steps={max_steps}: expected a step limit >= 1 (or unset: the environment's)")
    if max_steps is not None and max_steps > METAWORLD_PATH_LENGTH and benchmark_of(env_args) == "metaworld":
        raise ConfigError(
            f"max_steps={max_steps} exceeds MetaWorld's path length ({METAWORLD_PATH_LENGTH}) for "
            f"{task}; use at most {METAWORLD_PATH_LENGTH} (or leave it unset)"
        )


def _metaworld(
    task: str,
    env_args: Mapping[str, Any],
    seed: int,
    renderable: bool,
    max_steps: int | None,
    obs_needed: set[str] | None,
) -> Any:
    from prise.envs.metaworld import MetaWorldEnv

    check_step_limit(task, env_args, max_steps)
    gen = env_args.get("generation", {})
    kw = env_args.get("env_kwargs", {})
    pixels = gen.get("obs") == "pixels"
    size = int(kw.get("width", 84))
    return MetaWorldEnv(
        env_args.get("env_name", task),
        seed=seed,
        pixels=pixels,
        camera=kw.get("camera_name", "corner"),
        # pixel policies see the data's frames; videos (state policies' only frames) are drawn
        # at METAWORLD_VIDEO_SIZE or more
        size=size if pixels else max(size, METAWORLD_VIDEO_SIZE),
        fast_render=bool(gen.get("fast_render", True)),
        renderable=renderable,
        video_size=METAWORLD_VIDEO_SIZE if renderable else None,
    )


def _libero(
    task: str,
    env_args: Mapping[str, Any],
    seed: int,
    renderable: bool,
    max_steps: int | None,
    obs_needed: set[str] | None,
) -> Any:
    from prise.envs.libero import CAMERA_OF_KEY, VIDEO_KEY, LiberoEnv, find_task

    try:
        find_task(task)
    except (ImportError, ValueError) as err:
        raise NotImplementedError(f"{task}: no rollout environment for these env_args ({err})") from err
    size = int(env_args.get("env_kwargs", {}).get("camera_heights", 128))
    cameras = None
    if obs_needed is not None:
        cameras = [
            c for key, c in CAMERA_OF_KEY.items() if key in obs_needed or (renderable and key == VIDEO_KEY)
        ]
    return LiberoEnv(task, seed=seed, size=size, max_steps=max_steps or 600, cameras=cameras)


# benchmark name (a demo file's env_args "type") -> the builder of its environments. LIBERO's own
# files carry LIBERO's env_args, whose "type" is robosuite's env type (a number): they are LIBERO's.
# Adding a benchmark: one entry, and its generator writes its name as env_args["type"].
ENVS: dict[str, Callable[..., Any]] = {"metaworld": _metaworld, "libero": _libero}


def make_env(
    task: str,
    env_args: Mapping[str, Any],
    seed: int,
    renderable: bool = False,
    max_steps: int | None = None,
    obs_needed: set[str] | None = None,
) -> Any:
    """The environment a demo file was recorded in, with an evaluation seed of its own.

    The builder is the one `ENVS` names for the file's benchmark (`benchmark_of`). ``max_steps``
    sets the episode limit (default: MetaWorld's 500, LIBERO's 600 as in the authors'
    evaluation). ``obs_needed`` (observation keys) limits what a LIBERO env renders (default:
    both cameras).
    """
    benchmark = benchmark_of(env_args)
    if benchmark not in ENVS:
        raise NotImplementedError(
            f"{task}: no rollout environment for benchmark {benchmark!r}; known: {sorted(ENVS)}"
        )
    return ENVS[benchmark](task, env_args, seed, renderable, max_steps, obs_needed)
