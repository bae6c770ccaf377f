"""`ChunkTokenAgent`: plans a chunk of H actions per environment by decoding its token sequence,
plays it open loop, and plans again when it is used up (or every ``replan_every`` steps)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
import torch

from prise.policies.latent_agent import LatentPolicy, QueueAgent


class ChunkPlanner(LatentPolicy, Protocol):
    """What `ChunkTokenAgent` needs of its policy (`ChunkTokenPolicy` provides it)."""

    def plan_chunks(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]: ...


class ChunkTokenAgent(QueueAgent):
    """Plays decoded chunks in ``n`` environments at once.

    Args:
        policy: the chunk-token policy.
        task_emb: the task embedding ``(E,)`` (or ``None``).
        history: ``T``, the observation steps behind each latent.
        replan_every: play at most this many actions of a chunk before planning again
            (receding horizon; ``None``: the whole chunk).
        device: where the policy runs.
    """

    policy: ChunkPlanner

    def __init__(
        self,
        policy: ChunkPlanner,
        task_emb: np.ndarray | None,
        history: int,
        replan_every: int | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        super().__init__(policy, task_emb, history, device)
        if replan_every is not None and replan_every < 1:
            raise ValueError(f"replan_every must be >= 1, got {replan_every}")
        self.replan_every = replan_every
        self.plans = 0  # chunks planned, and how many of them decoded from malformed sequences
        self.malformed = 0

    @torch.no_grad()
    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        """Actions ``(k, A)`` of environments ``idx`` (default: all) for ``obs[key]: (k, ...)``."""
        idx, z = self._latents(obs, idx)
        empty = [j for j, i in enumerate(idx) if not self.queues[i]]
        if empty:
            chunks, malformed = self.policy.plan_chunks(z[empty])
            self.plans += len(empty)
            self.malformed += int(malformed.sum())
            chunks = chunks.float().cpu().numpy()
            for j, chunk in zip(empty, chunks, strict=True):
                self.queues[idx[j]].extend(chunk[: self.replan_every] if self.replan_every else chunk)
        return np.stack([self.queues[i].popleft() for i in idx])
