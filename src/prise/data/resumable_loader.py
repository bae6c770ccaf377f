"""`ResumableDataLoader`: a training loader that a run killed mid-epoch resumes exactly.

A checkpoint written mid-epoch (the few-shot runs write one every 1,000 steps, and their epochs are
a few dozen batches) used to restart its epoch's shuffle on resume: the loader drew a new
permutation, so the batches after the resume were not the uninterrupted run's, and a study job
killed and resumed gave another result than one run straight through.

Lightning saves and restores the state of a training loader that has ``state_dict`` and
``load_state_dict`` (its ``_Stateful`` protocol; `fit_loop.setup_data` loads it before the loader's
first iterator). This loader's state is its epoch's permutation seed and how many windows the
training steps have consumed. Consumed, not fetched: Lightning fetches one batch ahead (and
workers more), so what the sampler has yielded is not what was trained on. The count comes from
the trainer's batch progress (``batches_done``, set by the datamodule). That is why this is not
torchdata's ``StatefulDataLoader``: its state counts the batches its iterator yielded, one ahead
of training under Lightning's prefetch, and it patches torch's samplers on import. The resumed iterator then
replays the same permutation from the next unconsumed window, and is made without a draw from the
global generator: a DataLoader iterator draws its workers' base seed when it is made, which the
uninterrupted run did at its epoch's start, before the checkpoint kept the random state (measured:
with that draw, the dropout after the resume differed from step one). Workers' base seeds are
therefore not the uninterrupted run's; nothing random runs in our workers (augmentation runs on
the batch, in the main process).

`ResumableRandomSampler` draws its seed from the global torch generator exactly as
`torch.utils.data.RandomSampler` does (tested), so an uninterrupted run's batches, and every
archived record, are unchanged. It is a ``RandomSampler``, so Lightning still swaps in a
``DistributedSampler`` under DDP; the loader's state is then empty, as the random state's is
(`training/callbacks/random_state.py`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import torch
from torch.utils.data import DataLoader, RandomSampler


class ResumableRandomSampler(RandomSampler):
    """`RandomSampler` (no replacement, no generator of its own) that can replay its epoch's
    permutation from a given position (`resume_at`) once."""

    def __init__(self, data_source: Any) -> None:
        """
        Args:
            data_source: the dataset whose indices are shuffled.
        """
        super().__init__(data_source)
        self.epoch_seed: int | None = None  # the seed of the permutation being drawn from
        self._resume: tuple[int, int] | None = None

    def resume_at(self, epoch_seed: int, consumed: int) -> None:
        """Make the next iterator the permutation of ``epoch_seed`` from position ``consumed``."""
        self._resume = (int(epoch_seed), int(consumed))

    @property
    def resuming(self) -> bool:
        """Whether the next iterator replays a permutation (`resume_at`) rather than drawing one."""
        return self._resume is not None

    def __iter__(self) -> Iterator[int]:
        n = len(self.data_source)
        resume, self._resume = self._resume, None
        if resume is None:  # RandomSampler's own draw, so the stream is the same
            seed, consumed = int(torch.empty((), dtype=torch.int64).random_().item()), 0
        else:
            seed, consumed = resume
        self.epoch_seed = seed
        generator = torch.Generator()
        generator.manual_seed(seed)
        yield from torch.randperm(n, generator=generator).tolist()[consumed:]


class ResumableDataLoader(DataLoader):
    """A `DataLoader` over a `ResumableRandomSampler` whose state Lightning keeps in checkpoints.

    ``batches_done`` (set after construction) returns how many batches of the current epoch the
    training steps have finished, and ``epoch_batches`` how many the epoch has (fewer than the
    loader's under ``limit_train_batches``); without them, or with another sampler (DDP), the
    state is empty and a resume restarts the epoch's shuffle, as a plain loader does.
    """

    batches_done: Callable[[], int] | None = None
    epoch_batches: Callable[[], float] | None = None

    def state_dict(self) -> dict[str, int]:
        """``{"epoch_seed", "consumed"}`` mid-epoch; empty at an epoch's end (the next epoch draws
        its seed from the restored global generator, as the uninterrupted run's did)."""
        sampler, batches_done, epoch_batches = self.sampler, self.batches_done, self.epoch_batches
        if not isinstance(sampler, ResumableRandomSampler) or batches_done is None or epoch_batches is None:
            return {}
        if sampler.epoch_seed is None or self.batch_size is None:
            return {}
        done = batches_done()
        if done <= 0 or done >= epoch_batches():
            return {}
        return {"epoch_seed": sampler.epoch_seed, "consumed": done * self.batch_size}

    def __iter__(self) -> Any:
        if not (isinstance(self.sampler, ResumableRandomSampler) and self.sampler.resuming):
            return super().__iter__()
        state = torch.get_rng_state()  # the uninterrupted run drew the iterator's seed before its checkpoint
        iterator = super().__iter__()
        torch.set_rng_state(state)
        return iterator

    def load_state_dict(self, state: dict[str, int]) -> None:
        """Resume the permutation a `state_dict` names at its next iterator."""
        if state and isinstance(self.sampler, ResumableRandomSampler):
            self.sampler.resume_at(state["epoch_seed"], state["consumed"])
