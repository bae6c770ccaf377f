"""PRISE's action decoders psi(z_t, e_t) -> a_t: deterministic (L1) and Gaussian mixture (NLL)."""

from __future__ import annotations

import math

import torch
from torch import nn

from prise.nn.mlp import MLP, pairwise_forward


class DeterministicDecoder(nn.Module):
    """An MLP ``(z, e) -> a`` trained with an L1 loss (scripted MetaWorld demos; paper beta = 1).

    The loss is the paper's ``||psi(z, e) - a||_1``: summed over action dimensions, not averaged
    (the authors' stage-I code averages, their fine-tuning code sums; see docs/FIDELITY.md).

    Args:
        latent_dim: width of ``z``.
        code_dim: width of ``e``.
        action_dim: width of ``a``.
        hidden_dim: MLP hidden width.
        layers: MLP depth.
    """

    def __init__(
        self, latent_dim: int, code_dim: int, action_dim: int, hidden_dim: int = 1024, layers: int = 3
    ) -> None:
        super().__init__()
        self.net = MLP(latent_dim + code_dim, action_dim, hidden_dim, layers)

    def forward(self, z: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(torch.cat([z, e.to(z.dtype)], dim=-1)))

    def loss(self, z: torch.Tensor, e: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Per-step L1 error summed over action dimensions (Eq. 3), shape ``z.shape[:-1]``."""
        return (self.forward(z, e).float() - action.float()).abs().sum(-1)

    def loss_per_code(self, z: torch.Tensor, codebook: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``loss(z, e_c, a)`` for every code ``c``: ``z (..., D)``, ``codebook (C, E)``,
        ``action (..., A)`` -> ``(..., C)``, the first layer shared across codes (`pairwise_forward`)."""
        out = torch.tanh(pairwise_forward(self.net, z, codebook)).float()
        return (out - action.float()[..., None, :]).abs().sum(-1)

    def act(self, z: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        return self.forward(z, e)


class GMMDecoder(nn.Module):
    """A mixture of diagonal Gaussians over actions, tanh means and softplus scales, trained by
    negative log-likelihood (human LIBERO demos; paper: 5 modes, beta = 0.01).

    Args:
        latent_dim: width of ``z``.
        code_dim: width of ``e``.
        action_dim: width of ``a``.
        modes: mixture components.
        hidden_dim: MLP hidden width.
        layers: MLP depth.
        min_std: floor on the component scales.
    """

    def __init__(
        self,
        latent_dim: int,
        code_dim: int,
        action_dim: int,
        modes: int = 5,
        hidden_dim: int = 1024,
        layers: int = 3,
        min_std: float = 1e-4,
    ) -> None:
        super().__init__()
        self.modes, self.action_dim, self.min_std = modes, action_dim, min_std
        self.net = MLP(latent_dim + code_dim, modes * (2 * action_dim + 1), hidden_dim, layers)

    def params(self, z: torch.Tensor, e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Mixture logits ``(..., M)``, means and scales ``(..., M, A)``."""
        return self._split(self.net(torch.cat([z, e.to(z.dtype)], dim=-1)).float())

    def _split(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        m, a = self.modes, self.action_dim
        logits = out[..., :m]
        mean = torch.tanh(out[..., m : m + m * a]).unflatten(-1, (m, a))
        std = nn.functional.softplus(out[..., m + m * a :]).unflatten(-1, (m, a)) + self.min_std
        return logits, mean, std

    def loss(self, z: torch.Tensor, e: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Per-step negative log-likelihood of ``action``, shape ``z.shape[:-1]``."""
        return self._nll(self.params(z, e), action)

    def loss_per_code(self, z: torch.Tensor, codebook: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``loss(z, e_c, a)`` for every code ``c``: ``(..., D)``, ``(C, E)``, ``(..., A)`` ->
        ``(..., C)``."""
        params = self._split(pairwise_forward(self.net, z, codebook).float())
        return self._nll(params, action[..., None, :])

    @staticmethod
    def _nll(params: tuple[torch.Tensor, torch.Tensor, torch.Tensor], action: torch.Tensor) -> torch.Tensor:
        logits, mean, std = params
        x = action.float()[..., None, :]
        log_prob = (-0.5 * ((x - mean) / std).pow(2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
        return -torch.logsumexp(torch.log_softmax(logits, -1) + log_prob, dim=-1)

    def act(self, z: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """The mean of the most likely component (deterministic, as for evaluation)."""
        logits, mean, _ = self.params(z, e)
        idx = logits.argmax(-1)[..., None, None].expand(*mean.shape[:-2], 1, mean.shape[-1])
        return mean.gather(-2, idx).squeeze(-2)
