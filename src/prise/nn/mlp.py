"""A plain MLP, the building block of the low-dim encoders and the PRISE heads."""

from __future__ import annotations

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
