"""A plain MLP, the building block of the low-dim encoders and the PRISE heads."""

from __future__ import annotations

import torch
from torch import nn


class MLP(nn.Sequential):
    """``in_dim -> hidden x (layers-1) -> out_dim`` with ReLU (and optional LayerNorm) between layers.

    Args:
        in_dim: input width.
        out_dim: output width.
        hidden_dim: width of hidden layers.
        layers: number of Linear layers (1 is a single Linear).
        layer_norm: LayerNorm after each hidden Linear.
    """

    def __init__(
        self, in_dim: int, out_dim: int, hidden_dim: int = 256, layers: int = 2, layer_norm: bool = False
    ):
        mods: list[nn.Module] = []
        width = in_dim
        for _ in range(layers - 1):
            mods.append(nn.Linear(width, hidden_dim))
            if layer_norm:
                mods.append(nn.LayerNorm(hidden_dim))
            mods.append(nn.ReLU())
            width = hidden_dim
        mods.append(nn.Linear(width, out_dim))
        super().__init__(*mods)


def pairwise_forward(net: MLP, z: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
    """``net(cat([z_i, e_c]))`` for every pair, ``(..., N, D)`` x ``(C, E)`` -> ``(..., N, C, out)``.

    The first layer is linear in the concatenation, ``W [z; e] + b = W_z z + W_e e + b``, so it
    runs once per ``z`` and once per ``e`` and the pairs are formed by broadcasting: the same
    values as concatenating every pair, without the ``N * C`` first-layer products.
    """
    first = net[0]
    assert isinstance(first, nn.Linear)
    d = z.shape[-1]
    hz = nn.functional.linear(z, first.weight[:, :d], first.bias)  # (..., N, H)
    he = nn.functional.linear(e.to(z.dtype), first.weight[:, d:])  # (C, H)
    h = hz[..., :, None, :] + he
    for layer in list(net)[1:]:
        h = layer(h)
    return h
