"""`DemoWindowDataset.__getitems__` builds a batch with one copy per frame: it must be exactly the
default collate of the per-window samples, upright, at episode edges, cached or read lazily, in
the trainer process and in a loader worker."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, default_collate

from prise.data.datamodule import DemoDataModule
from prise.data.demo_dataset import identity_collate
from prise.data.demo_reader import DemoReader
from tests.conftest import LIBERO_FILE
from tests.data.test_libero_layout import LIBERO_KEYS


def _assert_same(got: dict, want: dict) -> None:
    assert got.keys() == want.keys() and got["obs"].keys() == want["obs"].keys()
    for key in want["obs"]:
        assert got["obs"][key].dtype == want["obs"][key].dtype
        torch.testing.assert_close(got["obs"][key], want["obs"][key], rtol=0, atol=0)
    for key in want.keys() - {"obs"}:
        assert got[key].dtype == want[key].dtype, key
        torch.testing.assert_close(got[key], want[key], rtol=0, atol=0)


@pytest.mark.parametrize("cache_images", [False, True])
def test_a_batch_is_the_collate_of_its_windows(libero_dir: Path, cache_images: bool) -> None:
    dm = DemoDataModule(
        libero_dir,
        tasks=["libero_90"],
        obs_keys=LIBERO_KEYS,
        history=4,
        future=2,
        val_fraction=0.0,
        batch_size=8,
        task_embedding="onehot",
        cache_images=cache_images,
    )
    dm.setup("fit")
    windows = dm.windows("train")
    # the first and last steps of episodes (clamped repeats), and steps in the middle
    ends = np.concatenate([windows.offsets[1:4] - 1, windows.offsets[:3]])
    indices = [int(i) for i in [*ends, 5, 31, 200]]
    _assert_same(windows.__getitems__(indices), default_collate([windows[i] for i in indices]))
    # frames come out upright (the file stores them upside down): the white bar is in the top rows
    frames = windows.__getitems__(indices)["obs"]["agentview"]
    assert (frames[:, :, :8] == 255).all() and (frames[:, :, 8:] < 255).all()


def test_a_loader_worker_sends_the_same_batches(libero_dir: Path) -> None:
    reader = DemoReader(libero_dir / "libero_90" / LIBERO_FILE, obs_keys=LIBERO_KEYS)
    dm = DemoDataModule(
        libero_dir, tasks=["libero_90"], obs_keys=LIBERO_KEYS, history=3, future=1, batch_size=16
    )
    dm.setup("fit")
    windows = dm.windows("train")
    sampler = [list(range(i, min(i + 16, len(windows)))) for i in range(0, len(windows), 16)]
    loader = DataLoader(windows, batch_sampler=sampler, num_workers=1, collate_fn=identity_collate)
    got = list(loader)
    assert len(got) == len(sampler) and reader.num_episodes == 12
    for batch, indices in zip(got, sampler, strict=True):
        _assert_same(batch, default_collate([windows[i] for i in indices]))
