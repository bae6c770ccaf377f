"""Rollout agents: ``reset()`` and ``act(obs) -> action`` over a batch of environments.

An agent keeps each environment's T-step history, padded at the start by repeating the first
observation exactly as training windows are. It keeps the history as per-step *tokens* (each
new observation goes through the modality encoders once, as in training), so a step costs one
frame's CNN pass plus the temporal transformer. `SkillAgent` also keeps each
environment's queue of pending codes: when a queue is empty, pi picks a token (argmax) and its
codes are queued; every step decodes the next code on the *current* observation,
``a_t = psi(z_t, e_t)`` (Zheng et al., 2024, Sec. 4.3).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import torch


class TokenHistory:
    """The last ``history`` steps of per-step tokens ``(n, T, M, D)`` of ``n`` environments.

    Rows are updated independently (``idx``), so environments can start episodes at different
    times; a restarted row is padded with its first new step, as training windows are.
    """

    def __init__(self, history: int) -> None:
        self.history = history
        self.tokens: torch.Tensor | None = None
        self.fresh = np.ones(0, dtype=bool)

    def reset(self, n: int = 0) -> None:
        """Forget everything; ``n`` environments start new episodes."""
        self.tokens, self.fresh = None, np.ones(n, dtype=bool)

    def restart(self, idx: Sequence[int]) -> None:
        """Environments ``idx`` start new episodes."""
        self.fresh[list(idx)] = True

    def push(self, step_tokens: torch.Tensor, idx: Sequence[int] | None = None) -> torch.Tensor:
        """Append one step ``(k, 1, M, D)`` to rows ``idx`` (default: all); returns their windows
        ``(k, T, M, D)``."""
        k = step_tokens.shape[0]
        idx = list(range(k)) if idx is None else list(idx)
        if self.tokens is None:
            n = max(len(self.fresh), max(idx) + 1)
            self.fresh = np.concatenate([self.fresh, np.ones(n - len(self.fresh), dtype=bool)])
            self.tokens = step_tokens.new_zeros(n, self.history, *step_tokens.shape[2:])
        rows = torch.as_tensor(idx, device=step_tokens.device)
        window = torch.cat([self.tokens[rows, 1:], step_tokens], dim=1)
        fresh = self.fresh[idx]
        if fresh.any():  # episode start: repeat the first observation
            f = torch.as_tensor(np.flatnonzero(fresh), device=step_tokens.device)
            window[f] = step_tokens[f].expand(-1, self.history, *step_tokens.shape[2:])
            self.fresh[idx] = False
        self.tokens[rows] = window
        return window


class LatentPolicy(Protocol):
    """Encoding an observation into per-step tokens and a token window into ``z_t``."""

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor: ...


def _window(policy: LatentPolicy, history: TokenHistory, obs: Mapping[str, np.ndarray],
            idx: Sequence[int], task_emb: torch.Tensor | None, device: torch.device) -> torch.Tensor:  # fmt: skip
    """Encode one step of environments ``idx`` into tokens, push them; their ``T``-step windows."""
    new = {k: torch.as_tensor(np.asarray(v), device=device)[:, None] for k, v in obs.items()}
    emb = None if task_emb is None else task_emb[None].expand(len(idx), -1)
    return history.push(policy.step_tokens(new, emb), idx)


def _latent(policy: LatentPolicy, history: TokenHistory, obs: Mapping[str, np.ndarray],
            idx: Sequence[int], task_emb: torch.Tensor | None, device: torch.device) -> torch.Tensor:  # fmt: skip
    """``z_t`` of environments ``idx`` after pushing this step (see `_window`)."""
    return policy.latent_from_tokens(_window(policy, history, obs, idx, task_emb, device))


class _LatentAgent:
    """What both agents share: the task embedding on the policy's device, each environment's
    token history, and ``z_t`` of environments ``idx``."""

    def __init__(
        self, policy: LatentPolicy, task_emb: np.ndarray | None, history: int, device: torch.device | str
    ) -> None:
        self.policy, self.device = policy, torch.device(device)
        self.task_emb = (
            None if task_emb is None else torch.as_tensor(task_emb, dtype=torch.float32, device=self.device)
        )
        self.history = TokenHistory(history)

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        self.history.reset(n)

    def restart(self, idx: Sequence[int]) -> None:
        """Environments ``idx`` start new episodes."""
        self.history.restart(idx)

    def _windows(
        self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None
    ) -> tuple[list[int], torch.Tensor]:
        """Push this step's tokens of environments ``idx`` (default: all); their ``T``-step windows."""
        idx = list(range(len(self.history.fresh))) if idx is None else list(idx)
        return idx, _window(self.policy, self.history, obs, idx, self.task_emb, self.device)

    def _latents(
        self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None
    ) -> tuple[list[int], torch.Tensor]:
        idx, window = self._windows(obs, idx)
        return idx, self.policy.latent_from_tokens(window)


class TokenPolicy(LatentPolicy, Protocol):
    """What `SkillAgent` needs of a skill-token policy (`SkillPolicy` provides it)."""

    tokenizer: Any

    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor: ...
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor: ...


class SkillAgent(_LatentAgent):
    """Plays skill tokens code by code in ``n`` environments at once.

    Args:
        policy: a skill-token policy (see `TokenPolicy`).
        task_emb: the task embedding ``(E,)`` (or ``None`` for models without a task token).
        history: ``T``, the observation steps behind each latent.
        max_open_loop: play at most this many codes of a token before asking pi again
            (``None``: the whole token).
        device: where the policy runs.
    """

    policy: TokenPolicy

    def __init__(
        self,
        policy: TokenPolicy,
        task_emb: np.ndarray | None,
        history: int,
        max_open_loop: int | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        super().__init__(policy, task_emb, history, device)
        self.max_open_loop = max_open_loop
        self.queues: list[deque[int]] = []

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        super().reset(n)
        self.queues = [deque() for _ in range(n)]

    def restart(self, idx: Sequence[int]) -> None:
        """Environments ``idx`` start new episodes."""
        super().restart(idx)
        for i in idx:
            self.queues[i].clear()

    def picked(self, env: int, token: int) -> None:
        """Called with each token pi picks, and the environment it is for (a hook; `prise
        diagnose` records them)."""

    @torch.no_grad()
    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        """Actions ``(k, A)`` of environments ``idx`` (default: all) for ``obs[key]: (k, ...)``."""
        idx, z = self._latents(obs, idx)
        empty = [j for j, i in enumerate(idx) if not self.queues[i]]
        if empty:
            tokens = self.policy.pick_tokens(z[empty]).tolist()
            for j, token in zip(empty, tokens, strict=True):
                self.picked(idx[j], int(token))
                codes = self.policy.tokenizer.token_codes(int(token))
                self.queues[idx[j]].extend(codes[: self.max_open_loop] if self.max_open_loop else codes)
        codes = torch.tensor([self.queues[i].popleft() for i in idx], device=self.device)
        return self.policy.decode(z, codes).float().cpu().numpy()


class ActionPolicy(LatentPolicy, Protocol):
    """What `ActionAgent` needs of a raw-action policy (`BCPolicy` provides it)."""

    def act_from_latent(self, z: torch.Tensor) -> torch.Tensor: ...


class ActionAgent(_LatentAgent):
    """Acts with a policy over raw actions (the BC baselines), one action per step.

    Args:
        policy: a raw-action policy (see `ActionPolicy`).
        task_emb: the task embedding ``(E,)`` or ``None``.
        history: ``T``.
        device: where the policy runs.
    """

    policy: ActionPolicy

    def __init__(
        self,
        policy: ActionPolicy,
        task_emb: np.ndarray | None,
        history: int,
        device: torch.device | str = "cpu",
    ) -> None:
        super().__init__(policy, task_emb, history, device)

    @torch.no_grad()
    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        """Actions ``(k, A)`` of environments ``idx`` (default: all) for ``obs[key]: (k, ...)``."""
        _, z = self._latents(obs, idx)
        return self.policy.act_from_latent(z).float().cpu().numpy()


class ChunkPolicy(Protocol):
    """What `ChunkAgent` needs of an action-chunking policy (`ActPolicy` provides it)."""

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def chunk_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor: ...


class ChunkAgent(_LatentAgent):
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
