"""What every rollout agent shares: ``reset()`` and ``act(obs) -> action`` over a batch of
environments, each environment's T-step history, and ``z_t``. The agents themselves live with
their policies (`prise.policies.prise.agent.SkillAgent`, `...bc.agent.ActionAgent`,
`...act.agent.ChunkAgent`).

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
from typing import Protocol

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


def _window(
    policy: LatentPolicy,
    history: TokenHistory,
    obs: Mapping[str, np.ndarray],
    idx: Sequence[int],
    task_emb: torch.Tensor | None,
    device: torch.device,
) -> torch.Tensor:
    """Encode one step of environments ``idx`` into tokens, push them; their ``T``-step windows."""
    new = {k: torch.as_tensor(np.asarray(v), device=device)[:, None] for k, v in obs.items()}
    emb = None if task_emb is None else task_emb[None].expand(len(idx), -1)
    return history.push(policy.step_tokens(new, emb), idx)


def _latent(
    policy: LatentPolicy,
    history: TokenHistory,
    obs: Mapping[str, np.ndarray],
    idx: Sequence[int],
    task_emb: torch.Tensor | None,
    device: torch.device,
) -> torch.Tensor:
    """``z_t`` of environments ``idx`` after pushing this step (see `_window`)."""
    return policy.latent_from_tokens(_window(policy, history, obs, idx, task_emb, device))


class LatentAgent:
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


class QueueAgent(LatentAgent):
    """A `LatentAgent` with each environment's queue of what it plays next (a skill token's
    codes, a decoded chunk's actions), emptied when its episode restarts."""

    def __init__(
        self, policy: LatentPolicy, task_emb: np.ndarray | None, history: int, device: torch.device | str
    ) -> None:
        super().__init__(policy, task_emb, history, device)
        self.queues: list[deque] = []

    def reset(self, n: int) -> None:
        """Start ``n`` new episodes."""
        super().reset(n)
        self.queues = [deque() for _ in range(n)]

    def restart(self, idx: Sequence[int]) -> None:
        """Environments ``idx`` start new episodes."""
        super().restart(idx)
        for i in idx:
            self.queues[i].clear()
