"""`DemoDataModule`: episode splits, batches, augmentation only in training, DataLoader workers."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import lightning.pytorch as pl
import pytest
import torch

from prise.data.datamodule import DemoDataModule, split_episodes
from tests.builders import quiet_trainer
from tests.conftest import STATE_TASKS


def test_split_is_disjoint_by_episode_and_deterministic() -> None:
    for n in (1, 2, 5, 50):
        train, val = split_episodes(n, 0.2, seed=3, task="reach-v3")
        assert set(train).isdisjoint(val) and sorted(train + val) == list(range(n)) and train
        assert split_episodes(n, 0.2, seed=3, task="reach-v3") == (train, val)
    assert split_episodes(50, 0.2, seed=3, task="a") != split_episodes(50, 0.2, seed=4, task="a")
    with pytest.raises(ValueError, match="val_fraction"):
        split_episodes(10, 1.0, seed=0, task="a")


def test_val_windows_come_only_from_val_episodes(state_data: Path) -> None:
    dm = DemoDataModule(state_data, STATE_TASKS, val_fraction=0.34, task_embedding="onehot")
    dm.setup("fit")
    assert dm.val_episodes and set(dm.train_episodes).isdisjoint(dm.val_episodes)
    assert len(dm.train_episodes) + len(dm.val_episodes) == 6
    val = dm.windows("val")
    seen = {val.episodes[val.locate(i)[0]] for i in range(len(val))}
    assert seen == set(dm.val_episodes)


def test_max_demos_per_task_for_few_shot(state_data: Path) -> None:
    dm = DemoDataModule(
        state_data, STATE_TASKS, max_demos_per_task=2, val_fraction=0.0, task_embedding="onehot"
    )
    dm.setup()
    assert sorted(dm.train_episodes) == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_obs_keys_choose_and_rename(state_data: Path) -> None:
    dm = DemoDataModule(
        state_data,
        STATE_TASKS,
        obs_keys={"proprio_8d": "proprio"},
        batch_size=5,
        history=2,
        future=1,
        task_embedding="onehot",
    )
    batch = next(iter(dm.train_dataloader()))
    assert list(batch["obs"]) == ["proprio_8d"] and batch["obs"]["proprio_8d"].shape == (5, 3, 8)
    with pytest.raises(ValueError, match="obs/rgb"):
        DemoDataModule(state_data, STATE_TASKS, obs_keys={"img": "rgb"}, task_embedding="onehot").setup()


def test_missing_task_file_is_named(state_data: Path) -> None:
    dm = DemoDataModule(state_data, ["reach-v3", "hammer-v3"], task_embedding="onehot")
    with pytest.raises(FileNotFoundError, match="hammer-v3_demo.hdf5"):
        dm.setup()


def test_augmentation_only_while_training(pixel_data: Path) -> None:
    dm = DemoDataModule(
        pixel_data, STATE_TASKS, batch_size=4, history=3, future=1, shift_pad=4, task_embedding="onehot"
    )
    batch = next(iter(dm.train_dataloader()))
    original = batch["obs"]["corner_rgb"].clone()
    dm.trainer = SimpleNamespace(training=False)  # type: ignore[assignment]
    assert torch.equal(dm.on_after_batch_transfer(batch, 0)["obs"]["corner_rgb"], original)
    torch.manual_seed(0)
    dm.trainer = SimpleNamespace(training=True)  # type: ignore[assignment]
    out = dm.on_after_batch_transfer(batch, 0)
    assert out["obs"]["corner_rgb"].shape == original.shape and not torch.equal(
        out["obs"]["corner_rgb"], original
    )
    assert torch.equal(out["obs"]["state"], batch["obs"]["state"])  # low-dim untouched


class _TinyModel(pl.LightningModule):
    """Just enough model to drive the datamodule through a real Trainer."""

    def __init__(self, action_dim: int) -> None:
        super().__init__()
        self.head = torch.nn.LazyLinear(action_dim)
        self.seen_images: list[torch.Tensor] = []

    def training_step(self, batch, batch_idx):
        self.seen_images.append(batch["obs"]["corner_rgb"])
        x = torch.cat([batch["obs"]["state"][:, -1], batch["task_emb"]], dim=-1)
        return torch.nn.functional.l1_loss(self.head(x), batch["actions"][:, 0])

    def validation_step(self, batch, batch_idx):
        self.log("val_seen", float(batch["actions"].shape[0]))

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)


def test_trainer_with_worker_processes(pixel_data: Path, tmp_path: Path) -> None:
    """h5py handles reopen in each worker; images arrive uint8, augmented, through a real fit."""
    dm = DemoDataModule(
        pixel_data,
        STATE_TASKS,
        batch_size=8,
        num_workers=2,
        history=4,
        future=2,
        val_fraction=0.5,
        task_embedding="onehot",
    )
    dm.setup()
    model = _TinyModel(dm.action_dim)
    trainer = quiet_trainer(tmp_path, max_steps=3, limit_val_batches=1, enable_checkpointing=False)
    trainer.fit(model, datamodule=dm)
    assert trainer.global_step == 3 and len(model.seen_images) == 3
    assert all(x.dtype == torch.uint8 and x.shape[1:] == (6, 84, 84, 3) for x in model.seen_images)
    (metrics,) = trainer.validate(model, datamodule=dm, verbose=False)
    assert metrics["val_seen"] > 0
