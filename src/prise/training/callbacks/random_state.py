"""`RandomStateCheckpoint`: a checkpoint carries the global random state, so a resumed run goes on
with the random numbers the uninterrupted run would have drawn.

A Lightning checkpoint holds weights, optimizer, loops and callback states, but no random state.
A process that resumes seeds its generators afresh (``seed_everything``), then builds and
initializes the module, so its next epoch's shuffle (the ``RandomSampler`` seeds itself from the
global torch generator), its dropout masks and its augmentation draws are not the ones the
uninterrupted run would have made. Measured on the CPU study's stage I (seed 6, killed at step
3,741 and resumed): the loss differs from the first logged row after the resume, and the stage I
that results is another model (results/bench/stage1-threads-s0-2026-12-18/).

This callback saves the torch, numpy and Python generators' states in every checkpoint and sets
them back when a checkpoint is restored (before the sanity check, which Lightning runs in an
isolated random state, and before the training loader's first iterator is made). A checkpoint
written at an epoch's end, as stage I's ``last.ckpt`` is, then continues the uninterrupted run's
random stream exactly (`tests/training/test_resume.py` kills a stage I after an epoch, resumes it,
and compares its losses and weights with the same run made without a stop). A checkpoint written
mid-epoch also needs the epoch's shuffle where it stopped: `DemoDataModule`'s training loader
(`data/resumable_loader.py`) keeps that, so such a resume is exact too
(`tests/data/test_resumable_loader.py`; with a plain loader all 65 weight tensors of a toy stage I
differed).

With several processes (DDP), each rank has its own state and the checkpoint is written by rank 0
alone; the state is then not restored (a warning says so) rather than copying rank 0's to every
rank. The shuffle there comes from `DistributedSampler`, seeded by the epoch, and resumes as it is.
States are stored as tensors and plain numbers, so ``torch.load(weights_only=True)`` reads them;
that is why this is not Lightning's private ``_collect_rng_states``, whose numpy state holds an
ndarray that such a load refuses (and `prise fit` reads a ``--ckpt_path`` that way first).
"""

from __future__ import annotations

import random
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch

from prise.core.user_warning import warn_user


def collect_random_state() -> dict[str, Any]:
    """The global torch (CPU and CUDA), numpy and Python generators' states, as tensors and numbers."""
    name, keys, pos, has_gauss, cached = np.random.get_state(legacy=True)
    version, internal, gauss = random.getstate()
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": str(name),
            "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": {
            "version": int(version),
            "internal": torch.tensor(internal, dtype=torch.int64),
            "gauss": gauss,
        },
    }
    if torch.cuda.is_available():
        state["torch.cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_random_state(state: dict[str, Any]) -> None:
    """Set the generators from `collect_random_state`'s dict."""
    torch.set_rng_state(state["torch"])
    if "torch.cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["torch.cuda"])
    n = state["numpy"]
    keys = n["keys"].numpy().astype(np.uint32)
    np.random.set_state((n["name"], keys, n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p["version"], tuple(int(v) for v in p["internal"].tolist()), p["gauss"]))


class RandomStateCheckpoint(pl.Callback):
    """Saves the global random state in each checkpoint and restores it on resume.

    Every `prise fit` gets it (like its checkpoint callback and `RunTiming`). A checkpoint from
    before it existed has no state; resuming from one warns that the run's random stream restarts.
    """

    def __init__(self) -> None:
        self._world_size = 1

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        self._world_size = trainer.world_size

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {"world_size": self._world_size}  # never empty: Lightning drops {}
        if self._world_size == 1:
            state["random_state"] = collect_random_state()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if self._world_size != 1:
            warn_user(
                f"resuming with {self._world_size} processes: the random state is not restored "
                "(each rank has its own); batches and dropout after the resume differ from an "
                "uninterrupted run's"
            )
            return
        state = state_dict.get("random_state")
        if state is None:
            warn_user(
                f"the checkpoint has no random state (written by {state_dict.get('world_size')} "
                "processes): batches and dropout after the resume differ from an uninterrupted run's"
            )
            return
        set_random_state(state)

    def on_load_checkpoint(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, checkpoint: dict[str, Any]
    ) -> None:
        if not any(k.startswith(type(self).__name__) for k in checkpoint.get("callbacks", {})):
            warn_user(
                "the checkpoint has no random state (written before prise saved it): batches and "
                "dropout after the resume differ from an uninterrupted run's"
            )
