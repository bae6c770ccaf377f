"""`gymnasium.make` builds our environments: the observation dict our data and policies use, the
goal variations and seeds our evaluations use, Gymnasium's API checks, an episode that terminates
on success, and a LIBERO task at our data's resolution."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import prise.envs.gymnasium_env  # noqa: F401  (registers the ids)
from prise.core.suites import MT50
from prise.envs.metaworld import MetaWorldEnv


def test_every_metaworld_task_is_registered_and_plays_as_our_wrapper() -> None:
    assert all(f"prise/{task}" in gymnasium.registry for task in MT50)
    env = gymnasium.make("prise/reach-v3")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=3, options={"variation": 2})
        ours = MetaWorldEnv("reach-v3", seed=0)
        try:
            expected = ours.reset(variation=2, seed=3)
        finally:
            ours.close()
        assert obs.keys() == expected.keys() and all(np.array_equal(obs[k], expected[k]) for k in obs)
        assert env.observation_space.contains(obs)
        from metaworld.policies import ENV_POLICY_MAP

        expert = ENV_POLICY_MAP["reach-v3"]()
        for _ in range(500):
            obs, _, terminated, truncated, info = env.step(expert.get_action(obs["state"]))
            if terminated or truncated:
                break
        assert terminated and not truncated and info["success"]  # ends on success, as our rollouts
    finally:
        env.close()


def test_pixels_at_the_size_asked_and_render_at_video_size() -> None:
    env = gymnasium.make("prise/MetaWorld-v0", task="push-v3", obs="pixels", size=64, render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=0)
        assert obs["corner_rgb"].shape == (64, 64, 3) and obs["corner_rgb"].dtype == np.uint8
        assert env.render().shape == (128, 128, 3)  # what our evaluation videos show
    finally:
        env.close()


@pytest.mark.slow
def test_a_libero_task_is_made_at_our_datas_resolution() -> None:
    env = gymnasium.make("prise/LIBERO-v0", task="KITCHEN_SCENE3_turn_on_the_stove", render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=0)
        assert obs["agentview_rgb"].shape == (128, 128, 3) and obs["joint_states"].shape == (7,)
        obs, _, terminated, truncated, _ = env.step(np.zeros(7, dtype=np.float32))
        assert not terminated and not truncated and env.observation_space.contains(obs)
    finally:
        env.close()
