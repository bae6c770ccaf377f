"""Windows at episode starts, middles and ends, and their contents in the dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prise.data.datamodule import DemoDataModule
from prise.data.windows import window_index


def brute_force(t: int, length: int, history: int, future: int) -> tuple[list[int], list[int], list[bool]]:
    obs = [min(max(s, 0), length - 1) for s in range(t - history + 1, t + future + 1)]
    act = [min(s, length - 1) for s in range(t, t + future + 1)]
    return obs, act, [s < length for s in range(t, t + future + 1)]


def test_window_at_episode_start_repeats_first_step() -> None:
    w = window_index(0, length=8, history=4, future=2)
    assert w.obs_steps.tolist() == [0, 0, 0, 0, 1, 2]
    assert w.action_steps.tolist() == [0, 1, 2] and w.valid.all()


def test_window_at_episode_end_masks_past_the_end() -> None:
    w = window_index(7, length=8, history=4, future=3)
    assert w.obs_steps.tolist() == [4, 5, 6, 7, 7, 7, 7]
    assert w.action_steps.tolist() == [7, 7, 7, 7]
    assert w.valid.tolist() == [True, False, False, False]


@pytest.mark.parametrize("history,future", [(1, 0), (3, 1), (10, 3), (5, 7)])
def test_windows_match_brute_force(history: int, future: int) -> None:
    for length in (1, 2, 6, 15):
        for t in range(length):
            w = window_index(t, length, history, future)
            obs, act, valid = brute_force(t, length, history, future)
            assert (
                w.obs_steps.tolist() == obs and w.action_steps.tolist() == act and w.valid.tolist() == valid
            )


def test_out_of_range_step_and_bad_sizes() -> None:
    with pytest.raises(IndexError):
        window_index(5, length=5, history=2, future=1)
    with pytest.raises(ValueError, match="history"):
        window_index(0, length=5, history=0, future=1)


def test_dataset_windows_hold_the_right_data(state_data: Path) -> None:
    dm = DemoDataModule(
        state_data,
        ["reach-v3", "drawer-close-v3"],
        history=3,
        future=2,
        val_fraction=0.0,
        task_embedding="onehot",
    )
    dm.setup()
    ds = dm.windows("train")
    assert len(ds) == sum(int(r.lengths.sum()) for r in dm.readers)
    for index in (0, 1, len(ds) // 2, len(ds) - 1):
        pos, t = ds.locate(index)
        task, ep = ds.episodes[pos]
        reader = dm.readers[task]
        length = int(reader.lengths[ep])
        sample = ds[index]
        obs, act, valid = brute_force(t, length, 3, 2)
        np.testing.assert_array_equal(sample["obs"]["state"].numpy(), reader.obs(ep, "state")[obs])
        np.testing.assert_array_equal(sample["actions"].numpy(), reader.actions(ep)[act])
        assert sample["valid"].tolist() == valid and int(sample["task_id"]) == task
        assert (int(sample["episode"]), int(sample["step"])) == (ep, t)
        assert sample["task_emb"].tolist() == np.eye(2)[task].tolist()
    last = ds[len(ds) - 1]
    assert last["valid"].tolist() == [True, False, False]


def test_episode_dataset_returns_whole_episodes(state_data: Path) -> None:
    dm = DemoDataModule(state_data, ["reach-v3"], val_fraction=0.0, task_embedding="onehot")
    episodes = dm.episodes("train")
    assert len(episodes) == 3
    ep = episodes[1]
    n = int(dm.readers[0].lengths[ep["episode"]])
    assert ep["actions"].shape == (n, 4) and ep["obs"]["state"].shape == (n, 39) and ep["task"] == "reach-v3"
