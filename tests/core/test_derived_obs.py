"""A derived observation key (the goal-hidden MetaWorld state) is the same in a demo file and in
its environment, and bad uses of it name the file and key."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from prise.core.derived_obs import METAWORLD_GOAL
from prise.data.demo_file import DemoFileError
from prise.data.demo_reader import DemoReader
from prise.envs.factory import make_selected_env

HIDDEN = {"state": "state_goal_hidden"}


def test_the_reader_zeroes_the_goal_and_keeps_the_rest(state_data: Path) -> None:
    path = state_data / "reach-v3_demo.hdf5"
    full, hidden = DemoReader(path), DemoReader(path, obs_keys=HIDDEN)
    for ep in range(full.num_episodes):
        state, seen = full.obs(ep, "state"), hidden.obs(ep, "state")
        assert np.abs(state[:, METAWORLD_GOAL]).sum() > 0  # reach's goal is in the full state
        assert not seen[:, METAWORLD_GOAL].any()
        np.testing.assert_array_equal(seen[:, :36], state[:, :36])
    assert hidden.obs_shapes()["state"] == full.obs_shapes()["state"]


def test_the_env_hides_the_goal_as_the_reader_does(state_data: Path) -> None:
    reader = DemoReader(state_data / "reach-v3_demo.hdf5", obs_keys=HIDDEN)
    plain = make_selected_env("reach-v3", reader.env_args, 3, False, {"state": ["state"]})
    env = make_selected_env("reach-v3", reader.env_args, 3, False, {"state": ["state_goal_hidden"]})
    try:
        full, seen = plain.reset(variation=2), env.reset(variation=2)
        assert np.abs(full["state"][METAWORLD_GOAL]).sum() > 0
        assert not seen["state"][METAWORLD_GOAL].any()
        np.testing.assert_array_equal(seen["state"][:36], full["state"][:36])
        action = np.full(4, 0.3, dtype=np.float32)
        full, seen = plain.step(action)[0], env.step(action)[0]
        assert not seen["state"][METAWORLD_GOAL].any()
        np.testing.assert_array_equal(seen["state"][:36], full["state"][:36])
    finally:
        plain.close()
        env.close()


def test_a_state_of_the_wrong_width_names_the_file_and_demo(state_data: Path, tmp_path: Path) -> None:
    path = tmp_path / "reach-v3_demo.hdf5"
    shutil.copy(state_data / "reach-v3_demo.hdf5", path)
    with h5py.File(path, "r+") as f:
        for demo in f["data"]:
            short = f[f"data/{demo}/obs/state"][:, :30]
            del f[f"data/{demo}/obs/state"]
            f[f"data/{demo}/obs/state"] = short
    with pytest.raises(DemoFileError, match=r"reach-v3_demo\.hdf5.*demo_\d+.*39-d state; got width 30"):
        DemoReader(path, obs_keys=HIDDEN)
    assert DemoReader(path).obs_shapes()["state"] == (30,)  # the file itself still reads


def test_a_file_without_the_base_key_names_it(libero_dir: Path) -> None:
    path = next(libero_dir.rglob("*.hdf5"))
    with pytest.raises(DemoFileError, match=r"obs/state.*obs_keys\.state"):
        DemoReader(path, obs_keys=HIDDEN)
