"""The LIBERO wrapper steps a LIBERO-90 task and yields a LIBERO file's keys, shapes and orientation."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest

from prise.data.demo_reader import DemoReader
from prise.envs.libero import LOWDIM_WIDTHS, LiberoEnv
from tests.conftest import write_libero_file

TASK = "KITCHEN_SCENE3_turn_on_the_stove"


@pytest.mark.slow
def test_libero_env_matches_the_file_layout(tmp_path: Path) -> None:
    # the authors evaluate LIBERO for 600 steps; the limit can be raised past robosuite's 1000
    assert inspect.signature(LiberoEnv).parameters["max_steps"].default == 600
    env = LiberoEnv(TASK, seed=0, size=128, settle_steps=2, depth=True, max_steps=1200)
    assert env.max_path_length == 1200 and env.env.env.horizon >= 1200
    obs = env.reset(variation=0)
    obs, reward, success, _ = env.step(np.zeros(7))
    env.close()
    # Keys, shapes and dtypes as in a LIBERO-layout file read by DemoReader.
    path = tmp_path / f"{TASK}_demo.hdf5"
    write_libero_file(path, lengths=[3])
    reader = DemoReader(path)
    for key in (
        "agentview_rgb",
        "eye_in_hand_rgb",
        "gripper_states",
        "joint_states",
        "ee_pos",
        "ee_ori",
        "ee_states",
    ):
        file_step = reader.obs(0, key, np.array([0]))[0]
        assert obs[key].shape == file_step.shape, key
    assert {k: v.shape for k, v in obs.items() if k in LOWDIM_WIDTHS} == {
        k: (w,) for k, w in LOWDIM_WIDTHS.items()
    }
    assert obs["agentview_rgb"].dtype == np.uint8 and not success and np.isfinite(reward)
    # Upright, as the reader returns the files' frames: the agentview camera looks down at the
    # table, so the top rows see farther than the bottom rows.
    depth = obs["agentview_depth"]
    assert depth[:16].mean() > depth[-16:].mean()
    assert obs["agentview_rgb"].std() > 10


def test_only_the_cameras_the_policy_reads_are_rendered() -> None:
    from prise.envs.factory import make_selected_env

    keys = {"agentview_rgb": ["agentview_rgb"], "proprio": ["gripper_states", "joint_states"]}
    env = make_selected_env(TASK, {}, 0, False, keys, max_steps=5)
    try:
        assert env.env.cameras == ["agentview"]
        assert env.env.env.env.camera_names == ["agentview"]  # robosuite renders one camera
        obs = env.reset(variation=0)
        assert set(obs) == {"agentview_rgb", "proprio"} and obs["proprio"].shape == (9,)
    finally:
        env.close()
    eye = make_selected_env(TASK, {}, 0, True, {"eye_in_hand_rgb": ["eye_in_hand_rgb"]}, max_steps=5)
    try:  # a recorded env keeps agentview for its video
        assert eye.env.cameras == ["agentview", "robot0_eye_in_hand"]
    finally:
        eye.close()


def test_the_benchmark_of_a_file_picks_its_environment() -> None:
    from prise.core.benchmark import benchmark_of
    from prise.envs.factory import ENVS, make_env

    assert benchmark_of({"type": "metaworld", "env_name": "reach-v3"}) == "metaworld"
    assert (
        benchmark_of({"type": 1, "env_name": "Libero_Kitchen_Tabletop_Manipulation"}) == "libero"
    )  # LIBERO's own
    assert set(ENVS) == {"metaworld", "libero"}
    with pytest.raises(NotImplementedError, match="no rollout environment for benchmark 'robocasa'"):
        make_env("pick", {"type": "robocasa"}, seed=0)
