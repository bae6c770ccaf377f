"""The skill-token policy head pi(sg(z_t)) -> logits over the vocabulary (PRISE stage III)."""

from __future__ import annotations

import torch
from torch import nn

from prise.nn.mlp import MLP


class TokenHead(nn.Module):
    """An MLP from the (frozen) latent state to one logit per skill token.

    Args:
        latent_dim: width of ``z``.
        vocab_size: ``|V|``.
        hidden_dim: MLP hidden width.
        layers: MLP depth.
    """

    def __init__(self, latent_dim: int, vocab_size: int, hidden_dim: int = 256, layers: int = 3) -> None:
        super().__init__()
        self.net = MLP(latent_dim, vocab_size, hidden_dim, layers, layer_norm=True)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z.detach())  # sg(z): the policy does not reshape the pretrained state space
