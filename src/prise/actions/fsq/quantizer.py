"""Finite scalar quantization (Mentzer et al., "Finite Scalar Quantization: VQ-VAE Made Simple",
ICLR 2024): each of d latent dimensions is bounded and rounded to one of L_i levels, so the
implicit codebook has prod(L_i) entries, none of which can fall out of use, and the gradient
passes the rounding straight through."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


class FiniteScalarQuantizer(nn.Module):
    """FSQ with per-dimension ``levels`` (e.g. ``(8, 5, 5, 5)``: 1,000 codes).

    Args:
        levels: levels of each latent dimension (each >= 2).
    """

    def __init__(self, levels: Sequence[int]) -> None:
        super().__init__()
        if not levels or any(int(n) < 2 for n in levels):
            raise ValueError(f"levels must be a non-empty list of integers >= 2, got {list(levels)}")
        self.register_buffer("levels", torch.tensor([int(n) for n in levels]), persistent=False)
        radix = torch.cumprod(torch.tensor([1, *[int(n) for n in levels[:-1]]]), 0)
        self.register_buffer("radix", radix, persistent=False)

    @property
    def dim(self) -> int:
        return len(self.levels)

    @property
    def num_codes(self) -> int:
        return int(torch.prod(self.levels))

    def _bound(self, z: torch.Tensor) -> torch.Tensor:
        """Squash each dimension into (-(L-1)/2, (L-1)/2), shifted by 1/2 for even L so that
        rounding gives exactly L values."""
        levels = self.levels.to(z.dtype)
        half = (levels - 1) * (1 + 1e-3) / 2
        offset = torch.where(self.levels % 2 == 0, 0.5, 0.0).to(z.dtype)
        shift = torch.atanh(offset / half)
        return torch.tanh(z + shift) * half - offset

    def forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Quantized values in [-1, 1] ``(..., d)`` (straight-through) and code indices ``(...,)``."""
        bounded = self._bound(z)
        rounded = bounded + (torch.round(bounded) - bounded).detach()
        return rounded / (self.levels // 2).to(z.dtype), self.index(torch.round(bounded))

    def index(self, rounded: torch.Tensor) -> torch.Tensor:
        """The code index of rounded values ``(..., d)`` (each in its level range)."""
        digits = (rounded + self.levels // 2).long()
        return (digits * self.radix).sum(-1)

    def values(self, index: torch.Tensor) -> torch.Tensor:
        """The quantized values in [-1, 1] ``(..., d)`` of code indices ``(...,)``."""
        digits = (index[..., None] // self.radix) % self.levels
        return (digits - self.levels // 2).float() / (self.levels // 2).float()
