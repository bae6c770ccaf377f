"""The training loader's shuffle: the same stream as torch's `RandomSampler` (so uninterrupted runs
and archived records are unchanged), and a checkpoint written mid-epoch resumes it where the
training steps left it, so a killed and resumed run is the run made without a stop."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from torch.utils.data import RandomSampler

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import PrisePretraining
from prise.data.resumable_loader import ResumableDataLoader, ResumableRandomSampler
from prise.training.callbacks.random_state import RandomStateCheckpoint
from tests.builders import quiet_trainer, state_datamodule
from tests.conftest import STATE_TASKS


def test_sampler_draws_random_samplers_stream_and_replays_from_a_position() -> None:
    data = list(range(37))
    torch.manual_seed(5)
    want = [list(RandomSampler(data)) for _ in range(3)]  # three epochs
    after = torch.rand(2)
    torch.manual_seed(5)
    sampler = ResumableRandomSampler(data)
    assert [list(sampler) for _ in range(3)] == want
    assert torch.equal(torch.rand(2), after)  # the global generator moved as RandomSampler moves it
    # resumed: epoch 2's permutation from its 11th index, without a draw from the global generator
    torch.manual_seed(5)
    list(RandomSampler(data))
    seed = int(torch.empty((), dtype=torch.int64).random_().item())  # what epoch 2 draws
    state = torch.get_rng_state()
    sampler.resume_at(seed, 10)
    assert list(sampler) == want[1][10:] and torch.equal(torch.get_rng_state(), state)
    assert list(sampler) != want[1][10:]  # once: the next epoch draws afresh


def test_loader_state_counts_trained_batches_not_fetched_ones() -> None:
    data = list(range(50))
    loader = ResumableDataLoader(data, batch_size=8, sampler=ResumableRandomSampler(data))
    assert loader.state_dict() == {}  # no progress source: nothing to resume
    done = 0
    loader.batches_done, loader.epoch_batches = lambda: done, lambda: 7
    it = iter(loader)
    batches = [next(it), next(it), next(it)]  # three fetched (one ahead of the two trained)
    done = 2
    state = loader.state_dict()
    assert state["consumed"] == 16 and state["epoch_seed"] == loader.sampler.epoch_seed
    fresh = ResumableDataLoader(data, batch_size=8, sampler=ResumableRandomSampler(data))
    fresh.load_state_dict(state)
    resumed = list(fresh)
    assert torch.equal(resumed[0], batches[2]) and sum(len(b) for b in resumed) == 50 - 16
    done = 7  # the epoch's last batch trained: the next epoch draws its own seed
    assert loader.state_dict() == {}
    done, loader.epoch_batches = 3, lambda: 3  # an epoch cut short (limit_train_batches): its end too
    assert loader.state_dict() == {}


class _Killed(Exception):
    """Raised by `_KillAt`: the process went away."""


class _KillAt(pl.Callback):
    """Stop training by an exception before the step ``step`` (after its checkpoint's step)."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_start(self, trainer: pl.Trainer, *args: object) -> None:
        if trainer.global_step == self.step:
            raise _Killed


def _fit(
    data: Path, root: Path, steps: int, kill_at: int | None = None, ckpt: Path | None = None
) -> tuple[dict, int]:
    """Train a small stage I (dropout on, so the random state matters) for ``steps``, a checkpoint
    every 10 steps: its weights and the batches in an epoch."""
    pl.seed_everything(0)
    dm = state_datamodule(data, STATE_TASKS, setup=False, batch_size=16, max_demos_per_task=None)
    model = PrisePretraining(
        NetworkSpec(latent_dim=32, depth=1, heads=2, dropout=0.1, code_dim=8, decoder_hidden=32),
        lr=1e-3,
        data_spec=dm.data_spec,
    )
    callbacks = [
        RandomStateCheckpoint(),
        ModelCheckpoint(dirpath=root / "checkpoints", every_n_train_steps=10, save_last=True, save_top_k=0),
    ]
    if kill_at is not None:
        callbacks.append(_KillAt(kill_at))
    trainer = quiet_trainer(root, max_steps=steps, callbacks=callbacks, num_sanity_val_steps=0)
    trainer.fit(model, datamodule=dm, ckpt_path=ckpt)
    return {k: v.clone() for k, v in model.state_dict().items()}, int(trainer.num_training_batches)


def test_run_killed_mid_epoch_resumes_to_the_uninterrupted_runs_weights(
    state_data: Path, tmp_path: Path
) -> None:
    straight, per_epoch = _fit(state_data, tmp_path / "straight", steps=45)
    assert per_epoch < 30 < 2 * per_epoch  # the checkpoint at step 30 is inside the second epoch
    with pytest.raises(_Killed):
        _fit(state_data, tmp_path / "killed", steps=45, kill_at=33)  # as if killed after step 33
    last = tmp_path / "killed" / "checkpoints" / "last.ckpt"
    saved = torch.load(last, map_location="cpu", weights_only=False)
    (state,) = saved["loops"]["fit_loop"]["state_dict"]["combined_loader"]
    assert saved["global_step"] == 30 and state["consumed"] == (30 - per_epoch) * 16
    resumed, _ = _fit(state_data, tmp_path / "killed", steps=45, ckpt=last)
    differing = [k for k, v in straight.items() if not torch.equal(v, resumed[k])]
    assert not differing
