"""PRISE's latent dynamics T(z, e) and the BYOL-style projector P and predictor Q
(Grill et al., 2020; Zheng et al., 2024, Eq. 2)."""

from __future__ import annotations

import torch
from torch import nn

from prise.nn.mlp import MLP


class LatentDynamics(nn.Module):
    """``z_{t+1} = T(z_t, e_t)``: an MLP over the latent state and the code vector, LayerNorm'd.

    Args:
        latent_dim: width of ``z``.
        code_dim: width of ``e``.
        hidden_dim: MLP hidden width.
        layers: MLP depth.
    """

    def __init__(self, latent_dim: int, code_dim: int, hidden_dim: int = 512, layers: int = 3) -> None:
        super().__init__()
        self.net = MLP(latent_dim + code_dim, latent_dim, hidden_dim, layers)
        self.norm = nn.LayerNorm(latent_dim)

    def forward(self, z: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        return self.norm(self.net(torch.cat([z, e.to(z.dtype)], dim=-1)))


class BYOLHeads(nn.Module):
    """Projector ``P`` (2 layers) and predictor ``Q`` (1 layer) for the latent-dynamics loss
    ``-cos(Q(P(z_hat)), sg(P(z)))``.

    Args:
        latent_dim: width of ``z``.
        proj_dim: width of the projection.
        hidden_dim: projector hidden width.
    """

    def __init__(self, latent_dim: int, proj_dim: int = 128, hidden_dim: int = 512) -> None:
        super().__init__()
        self.projector = MLP(latent_dim, proj_dim, hidden_dim, layers=2)
        self.predictor = nn.Linear(proj_dim, proj_dim)

    def loss(self, z_pred: torch.Tensor, z_target: torch.Tensor) -> torch.Tensor:
        """Per-step ``-cos(Q(P(z_pred)), sg(P(z_target)))``, shape ``z_pred.shape[:-1]``."""
        online = self.predictor(self.projector(z_pred))
        with torch.no_grad():
            target = self.projector(z_target)
        return -nn.functional.cosine_similarity(online.float(), target.float(), dim=-1)
