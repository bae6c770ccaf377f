"""`ChunkAgent`: acts with an action-chunking policy (ACT), with or without temporal ensembling."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
import torch

from prise.policies.latent_agent import LatentAgent


class ChunkPolicy(Protocol):
    """What `ChunkAgent` needs of an action-chunking policy (`ActPolicy` provides it)."""

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def chunk_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor: ...


class ChunkAgent(LatentAgent):
    """Acts with an action-chunking policy (ACT): each query predicts the next ``k`` actions.

    With ``temporal_ensemble`` (the ACT paper's Algorithm 2) the policy is queried every step
    and the action for step t is the weighted mean of every chunk's prediction for t, with weights
    ``w_i = exp(-m * i)``, ``i = 0`` the oldest chunk; otherwise a chunk is played to its end
    before the next query (plain chunking). The chunks are kept per environment.

    Args:
        policy: an action-chunking policy (see `ChunkPolicy`).
        task_emb: the task embedding ``(E,)`` or ``None``.
        history: ``T``.
        chunk_size: ``k``.
        temporal_ensemble: ensemble overlapping chunks (``False``: play each chunk open loop).
        ensemble_coeff: ``m`` (ACT: 0.01).
        device: where the policy runs.
    """

    policy: ChunkPolicy  # type: ignore[assignment]

    def __init__(
        self,
        policy: ChunkPolicy,
        task_emb: np.ndarray | None,
        history: int,
        chunk_size: int,
        temporal_ensemble: bool = True,
        ensemble_coeff: float = 0.01,
        device: torch.device | str = "cpu",
    ) -> None:
        super().__init__(policy, task_emb, history, device)  # type: ignore[arg-type]
        self.chunk_size, self.temporal_ensemble, self.ensemble_coeff = (
            chunk_size,
            temporal_ensemble,
            ensemble_coeff,
        )
        self.chunks: list[
            list[tuple[int, np.ndarray]]
        ] = []  # per env: (actions used, chunk (k, A)), oldest first

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        super().reset(n)
        self.chunks = [[] for _ in range(n)]

    def restart(self, idx: Sequence[int]) -> None:
        """Environments ``idx`` start new episodes."""
        super().restart(idx)
        for i in idx:
            self.chunks[i] = []

    @torch.no_grad()
    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        """Actions ``(k, A)`` of environments ``idx`` (default: all) for ``obs[key]: (k, ...)``."""
        idx, window = self._windows(obs, idx)  # every step enters the history
        query = [j for j, i in enumerate(idx) if self.temporal_ensemble or not self.chunks[i]]
        if query:
            chunks = self.policy.chunk_from_tokens(window[query]).float().cpu().numpy()
            for j, chunk in zip(query, chunks, strict=True):
                self.chunks[idx[j]].append((0, chunk))
        return np.stack([self._next(i) for i in idx])

    def _next(self, i: int) -> np.ndarray:
        """The action of environment ``i`` for this step, from its chunks (oldest first)."""
        live = self.chunks[i]
        preds = np.stack([chunk[used] for used, chunk in live])
        weights = np.exp(-self.ensemble_coeff * np.arange(len(live)))
        self.chunks[i] = [(used + 1, chunk) for used, chunk in live if used + 1 < len(chunk)]
        return (weights[:, None] * preds).sum(0) / weights.sum()
