"""The DrQ-v2 image encoder for 84x84 frames (Yarats et al., 2022), as PRISE used for MetaWorld."""

from __future__ import annotations

import torch
from torch import nn


class DrQEncoder(nn.Module):
    """4 conv layers of 32 channels (3x3; the first with stride 2), then Linear -> LayerNorm -> Tanh.

    Args:
        image_shape: ``(H, W, C)`` of one frame (uint8, upright).
        out_dim: width of the projected feature.
    """

    def __init__(self, image_shape: tuple[int, int, int] = (84, 84, 3), out_dim: int = 256) -> None:
        super().__init__()
        h, w, c = image_shape
        self.convnet = nn.Sequential(
            nn.Conv2d(c, 32, 3, stride=2),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.convnet(torch.zeros(1, c, h, w)).shape[1]
        self.projection = nn.Sequential(nn.Linear(flat, out_dim), nn.LayerNorm(out_dim), nn.Tanh())

    def forward(self, frames: torch.Tensor, task_emb: torch.Tensor | None = None) -> torch.Tensor:
        """``(N, H, W, C)`` uint8 frames -> ``(N, out_dim)``; ``task_emb`` is unused (no FiLM)."""
        # NHWC -> NCHW as a view is channels_last in memory, the fast layout for CPU convolutions.
        x = frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5
        return self.projection(self.convnet(x))
