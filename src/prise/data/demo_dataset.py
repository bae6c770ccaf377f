"""Torch datasets over demo files: training windows (stages I and III) and whole episodes (stage II)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset, get_worker_info

from prise.data.demo_reader import DemoReader
from prise.data.windows import window_index

EpisodeRef = tuple[int, int]  # (task index = reader index, episode index within that file)


class DemoWindowDataset(Dataset):
    """Every step of the given episodes as a window (see :mod:`prise.data.windows`).

    A sample is ``{"obs": {key: (T+K, ...)}, "actions": (K+1, A), "valid": (K+1,), "task_id": (),
    "task_emb": (E,), "episode": (), "step": ()}``, where ``episode`` is the demo's index in its file
    and ``step`` is t (so per-step labels, e.g. skill-token targets, can be looked up); images stay
    uint8 ``(T+K, H, W, 3)`` until the model normalizes them.

    Args:
        readers: one :class:`DemoReader` per task; the reader's position is the task id.
        episodes: ``(task id, episode index)`` pairs to draw windows from.
        history: ``T``, observation steps behind each latent state.
        future: ``K``, dynamics steps rolled forward.
        task_emb: ``(num_tasks, E)`` task embeddings, row ``i`` for task ``i``.
    """

    def __init__(
        self,
        readers: Sequence[DemoReader],
        episodes: Sequence[EpisodeRef],
        history: int,
        future: int,
        task_emb: np.ndarray,
    ) -> None:
        self.readers, self.episodes = list(readers), list(episodes)
        self.history, self.future = history, future
        self.task_emb = torch.as_tensor(task_emb, dtype=torch.float32)
        lengths = np.array([readers[r].lengths[e] for r, e in self.episodes], dtype=np.int64)
        self.lengths = lengths
        self.offsets = np.concatenate([[0], np.cumsum(lengths)])
        self._specs: dict[str, tuple[tuple[int, ...], np.dtype]] | None = None

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """Flat sample index -> (position in ``episodes``, step t)."""
        if not 0 <= index < len(self):
            raise IndexError(f"window {index} out of range for {len(self)} windows")
        pos = int(np.searchsorted(self.offsets, index, side="right") - 1)
        return pos, int(index - self.offsets[pos])

    def __getitem__(self, index: int) -> dict[str, Any]:
        pos, t = self.locate(index)
        task, ep = self.episodes[pos]
        reader = self.readers[task]
        idx = window_index(t, int(self.lengths[pos]), self.history, self.future)
        obs = {k: torch.from_numpy(reader.obs(ep, k, idx.obs_steps)) for k in reader.obs_keys}
        return {
            "obs": obs,
            "actions": torch.from_numpy(reader.actions(ep)[idx.action_steps]),
            "valid": torch.from_numpy(idx.valid),
            "task_id": torch.tensor(task, dtype=torch.long),
            "task_emb": self.task_emb[task],
            "episode": torch.tensor(ep, dtype=torch.long),
            "step": torch.tensor(t, dtype=torch.long),
        }

    def __getitems__(self, indices: Sequence[int]) -> dict[str, Any]:
        """A whole batch, equal to the default collate of ``[self[i] for i in indices]``, with each
        observation frame copied once: into the batch (in a loader worker, straight into the shared
        memory the batch travels in). Pass ``collate_fn=identity_collate`` to a DataLoader."""
        located = [self.locate(int(i)) for i in indices]
        n, steps = len(located), self.history + self.future
        if self._specs is None:  # every reader of one dataset has the same keys and shapes
            self._specs = self.readers[0].obs_specs()
        obs = {k: _batch_tensor(n, (steps, *shape), dtype) for k, (shape, dtype) in self._specs.items()}
        arrays = {k: v.numpy() for k, v in obs.items()}
        actions = np.empty((n, self.future + 1, self.readers[0].action_dim), dtype=np.float32)
        valid = np.empty((n, self.future + 1), dtype=bool)
        task_id, episode, step = (np.empty(n, dtype=np.int64) for _ in range(3))
        for row, (pos, t) in enumerate(located):
            task, ep = self.episodes[pos]
            reader = self.readers[task]
            idx = window_index(t, int(self.lengths[pos]), self.history, self.future)
            for k, out in arrays.items():
                reader.obs_into(ep, k, idx.obs_steps, out[row])
            actions[row] = reader.actions(ep)[idx.action_steps]
            valid[row] = idx.valid
            task_id[row], episode[row], step[row] = task, ep, t
        task_ids = torch.from_numpy(task_id)
        return {
            "obs": obs,
            "actions": torch.from_numpy(actions),
            "valid": torch.from_numpy(valid),
            "task_id": task_ids,
            "task_emb": self.task_emb[task_ids],
            "episode": torch.from_numpy(episode),
            "step": torch.from_numpy(step),
        }


def _batch_tensor(n: int, shape: tuple[int, ...], dtype: np.dtype) -> torch.Tensor:
    """An uninitialized ``(n, *shape)`` batch tensor; in a DataLoader worker, in shared memory, so
    sending it to the trainer copies nothing (as the default collate does)."""
    kind = torch.from_numpy(np.empty(0, dtype=dtype)).dtype
    if get_worker_info() is None:
        return torch.empty((n, *shape), dtype=kind)
    numel = n * int(np.prod(shape))
    storage = torch.empty(0, dtype=kind)._typed_storage()._new_shared(numel)
    return torch.empty(0, dtype=kind).new(storage).resize_(n, *shape)


class DemoEpisodeDataset(Dataset):
    """Whole episodes, unaugmented, for encoding every trajectory into codes (stage II).

    A sample is ``{"obs": {key: (L, ...)}, "actions": (L, A), "task_id": (), "task_emb": (E,),
    "task": str, "episode": int}``. Use ``batch_size=None`` in a DataLoader: lengths differ.
    """

    def __init__(
        self, readers: Sequence[DemoReader], episodes: Sequence[EpisodeRef], task_emb: np.ndarray
    ) -> None:
        self.readers, self.episodes = list(readers), list(episodes)
        self.task_emb = torch.as_tensor(task_emb, dtype=torch.float32)

    def __len__(self) -> int:
        return len(self.episodes)

    def __getitem__(self, index: int) -> dict[str, Any]:
        task, ep = self.episodes[index]
        reader = self.readers[task]
        data = reader.episode(ep)
        return {
            "obs": {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in data["obs"].items()},
            "actions": torch.from_numpy(data["actions"]),
            "task_id": torch.tensor(task, dtype=torch.long),
            "task_emb": self.task_emb[task],
            "task": reader.task,
            "episode": ep,
        }


class StepIndexDataset(Dataset):
    """The steps of `DemoWindowDataset` without their observations: ``{"task_id", "episode",
    "step"}``, for a model that keeps its own per-step tables (stage III's cached latents).

    ``__getitems__`` serves a whole batch with three tensor gathers (no per-sample Python), so a
    DataLoader over it costs microseconds per batch; pass ``collate_fn=identity_collate``.

    Args:
        windows: the window dataset whose steps to serve.
    """

    def __init__(self, windows: DemoWindowDataset) -> None:
        pos = np.repeat(np.arange(len(windows.episodes)), windows.lengths)
        refs = np.asarray(windows.episodes, dtype=np.int64).reshape(-1, 2)
        self.task_id = torch.as_tensor(refs[pos, 0])
        self.episode = torch.as_tensor(refs[pos, 1])
        self.step = torch.as_tensor(np.arange(len(windows)) - windows.offsets[pos])

    def __len__(self) -> int:
        return len(self.step)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        return self.__getitems__([index])

    def __getitems__(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        idx = torch.as_tensor(indices, dtype=torch.long)
        return {"task_id": self.task_id[idx], "episode": self.episode[idx], "step": self.step[idx]}


def identity_collate(batch: Any) -> Any:
    """The batch as a dataset's ``__getitems__`` built it."""
    return batch
