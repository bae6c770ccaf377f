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
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import torch


class TokenHistory:
    """The last ``history`` steps of per-step tokens ``(n, T, M, D)`` of ``n`` environments."""

    def __init__(self, history: int) -> None:
        self.history = history
        self.tokens: torch.Tensor | None = None

    def reset(self) -> None:
        self.tokens = None

    def push(self, step_tokens: torch.Tensor) -> torch.Tensor:
        """Append one step ``(n, 1, M, D)``; returns the window ``(n, T, M, D)``."""
        if self.tokens is None:  # episode start: repeat the first observation, as the data does
            self.tokens = step_tokens.expand(-1, self.history, *step_tokens.shape[2:]).clone()
        else:
            self.tokens = torch.cat([self.tokens[:, 1:], step_tokens], dim=1)
        return self.tokens


class LatentPolicy(Protocol):
    """Encoding an observation into per-step tokens and a token window into ``z_t``."""

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor: ...
    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor: ...


def _latent(policy: LatentPolicy, history: TokenHistory, obs: Mapping[str, np.ndarray],
            task_emb: torch.Tensor | None, device: torch.device) -> torch.Tensor:  # fmt: skip
    new = {k: torch.as_tensor(np.asarray(v), device=device)[:, None] for k, v in obs.items()}
    n = next(iter(new.values())).shape[0]
    emb = None if task_emb is None else task_emb[None].expand(n, -1)
    return policy.latent_from_tokens(history.push(policy.step_tokens(new, emb)))


class TokenPolicy(LatentPolicy, Protocol):
    """What `SkillAgent` needs of a skill-token policy (`SkillPolicy` provides it)."""

    tokenizer: Any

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
        self.history = TokenHistory(history)
        self.queues: list[deque[int]] = []
        self.tokens_picked = 0

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        self.history.reset()
        self.queues = [deque() for _ in range(n)]

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Actions ``(n, A)`` for observations ``obs[key]: (n, ...)``."""
        z = _latent(self.policy, self.history, obs, self.task_emb, self.device)
        empty = [i for i, q in enumerate(self.queues) if not q]
        if empty:
            tokens = self.policy.pick_tokens(z[empty]).tolist()
            self.tokens_picked += len(tokens)
            for i, token in zip(empty, tokens, strict=True):
                codes = self.policy.tokenizer.token_codes(int(token))
                self.queues[i].extend(codes[: self.max_open_loop] if self.max_open_loop else codes)
        codes = torch.tensor([q.popleft() for q in self.queues], device=self.device)
        return self.policy.decode(z, codes).float().cpu().numpy()


class ActionPolicy(LatentPolicy, Protocol):
    """What `ActionAgent` needs of a raw-action policy (`BCPolicy` provides it)."""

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
        self.history = TokenHistory(history)

    def reset(self, n: int) -> None:
        self.history.reset()

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        with torch.no_grad():
            z = _latent(self.policy, self.history, obs, self.task_emb, self.device)
            return self.policy.act_from_latent(z).float().cpu().numpy()
