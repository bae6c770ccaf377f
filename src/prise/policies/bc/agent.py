"""`ActionAgent`: acts with a policy over raw actions (the BC baselines), one action per step."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
import torch

from prise.policies.latent_agent import LatentAgent, LatentPolicy


class ActionPolicy(LatentPolicy, Protocol):
    """What `ActionAgent` needs of a raw-action policy (`BCPolicy` provides it)."""

    def act_from_latent(self, z: torch.Tensor) -> torch.Tensor: ...


class ActionAgent(LatentAgent):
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
