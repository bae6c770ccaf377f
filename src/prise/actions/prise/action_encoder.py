"""PRISE's action encoder: (sg(z_t), a_t) -> query q_t, which the quantizer maps to a code."""

from __future__ import annotations

import torch
from torch import nn

from prise.nn.mlp import MLP


class ActionEncoder(nn.Module):
    """An MLP on the concatenation of the (stop-gradient) latent state and the action.

    Args:
        latent_dim: width of ``z``.
        action_dim: width of ``a``.
        code_dim: width of the query (= code width).
        hidden_dim: MLP hidden width.
        layers: MLP depth.
    """

    def __init__(
        self, latent_dim: int, action_dim: int, code_dim: int, hidden_dim: int = 256, layers: int = 3
    ) -> None:
        super().__init__()
        self.net = MLP(latent_dim + action_dim, code_dim, hidden_dim, layers)

    def forward(self, z: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        # sg(z): the code explains the action given the state; it must not reshape the state.
        return self.net(torch.cat([z.detach(), action.to(z.dtype)], dim=-1))
