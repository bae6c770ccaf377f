"""`SkillAgent`: plays PRISE's skill tokens code by code; when a queue is empty, pi picks a token
(argmax), and every step decodes the next code on the *current* observation,
``a_t = psi(z_t, e_t)`` (Zheng et al., 2024, Sec. 4.3)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import torch

from prise.policies.latent_agent import LatentPolicy, QueueAgent


class TokenPolicy(LatentPolicy, Protocol):
    """What `SkillAgent` needs of a skill-token policy (`SkillPolicy` provides it)."""

    tokenizer: Any

    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor: ...
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor: ...


class SkillAgent(QueueAgent):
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
