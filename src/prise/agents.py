"""Rollout agents: ``reset()`` and ``act(obs) -> action`` over a batch of environments.

An agent keeps each environment's T-step observation history, padded at the start by repeating
the first observation exactly as training windows are. `SkillAgent` also keeps each
environment's queue of pending codes: when a queue is empty, pi picks a token (argmax) and its
codes are queued; every step decodes the next code on the *current* observation,
``a_t = psi(z_t, e_t)`` (Zheng et al., 2024, Sec. 4.3).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import torch


class ObservationHistory:
    """The last ``history`` observations of ``n`` environments, as model-ready tensors ``(n, T, ...)``."""

    def __init__(self, history: int, device: torch.device | str = "cpu") -> None:
        self.history, self.device = history, torch.device(device)
        self.buffers: dict[str, torch.Tensor] | None = None

    def reset(self) -> None:
        self.buffers = None

    def push(self, obs: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
        new = {k: torch.as_tensor(np.asarray(v), device=self.device)[:, None] for k, v in obs.items()}
        if self.buffers is None:  # episode start: repeat the first observation, as the data does
            self.buffers = {k: v.expand(-1, self.history, *v.shape[2:]).clone() for k, v in new.items()}
        else:
            self.buffers = {k: torch.cat([self.buffers[k][:, 1:], new[k]], dim=1) for k in new}
        return self.buffers


class TokenPolicy(Protocol):
    """What `SkillAgent` needs of a skill-token policy (`SkillPolicy` provides it)."""

    tokenizer: Any

    def latent(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor: ...
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor: ...


class SkillAgent:
    """Plays skill tokens code by code in ``n`` environments at once.

    Args:
        policy: a skill-token policy (see `TokenPolicy`).
        task_emb: the task embedding ``(E,)`` (or ``None`` for models without a task token).
        history: ``T``, the observation steps behind each latent.
        max_open_loop: play at most this many codes of a token before asking pi again
            (``None``: the whole token).
        device: where the policy runs.
    """

    def __init__(
        self,
        policy: TokenPolicy,
        task_emb: np.ndarray | None,
        history: int,
        max_open_loop: int | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        self.policy, self.max_open_loop, self.device = policy, max_open_loop, torch.device(device)
        self.task_emb = (
            None if task_emb is None else torch.as_tensor(task_emb, dtype=torch.float32, device=self.device)
        )
        self.history = ObservationHistory(history, device)
        self.queues: list[deque[int]] = []
        self.tokens_picked = 0

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        self.history.reset()
        self.queues = [deque() for _ in range(n)]

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Actions ``(n, A)`` for observations ``obs[key]: (n, ...)``."""
        hist = self.history.push(obs)
        n = len(self.queues)
        emb = None if self.task_emb is None else self.task_emb[None].expand(n, -1)
        z = self.policy.latent(hist, emb)
        empty = [i for i, q in enumerate(self.queues) if not q]
        if empty:
            tokens = self.policy.pick_tokens(z[empty]).tolist()
            self.tokens_picked += len(tokens)
            for i, token in zip(empty, tokens, strict=True):
                codes = self.policy.tokenizer.token_codes(int(token))
                self.queues[i].extend(codes[: self.max_open_loop] if self.max_open_loop else codes)
        codes = torch.tensor([q.popleft() for q in self.queues], device=self.device)
        return self.policy.decode(z, codes).float().cpu().numpy()


class ActionPolicy(Protocol):
    """What `ActionAgent` needs of a raw-action policy (`BCPolicy` provides it)."""

    def latent(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def act_from_latent(self, z: torch.Tensor) -> torch.Tensor: ...


class ActionAgent:
    """Acts with a policy over raw actions (the BC baselines), one action per step.

    Args:
        policy: a raw-action policy (see `ActionPolicy`).
        task_emb: the task embedding ``(E,)`` or ``None``.
        history: ``T``.
        device: where the policy runs.
    """

    def __init__(
        self,
        policy: ActionPolicy,
        task_emb: np.ndarray | None,
        history: int,
        device: torch.device | str = "cpu",
    ) -> None:
        self.policy, self.device = policy, torch.device(device)
        self.task_emb = (
            None if task_emb is None else torch.as_tensor(task_emb, dtype=torch.float32, device=self.device)
        )
        self.history = ObservationHistory(history, device)
        self.n = 0

    def reset(self, n: int) -> None:
        self.history.reset()
        self.n = n

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        hist = self.history.push(obs)
        emb = None if self.task_emb is None else self.task_emb[None].expand(self.n, -1)
        with torch.no_grad():
            return self.policy.act_from_latent(self.policy.latent(hist, emb)).float().cpu().numpy()
