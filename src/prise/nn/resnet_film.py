"""LIBERO's ResNet-T image encoder: a ResNet-18 trunk (first two stages) with FiLM on the task
embedding and a spatial-softmax head (Liu et al., 2023, LIBERO; Perez et al., 2018, FiLM;
Levine et al., 2016, spatial softmax)."""

from __future__ import annotations

import torch
from torch import nn


class FiLM(nn.Module):
    """Feature-wise affine modulation ``x * (1 + gamma(c)) + beta(c)`` from a conditioning vector."""

    def __init__(self, cond_dim: int, channels: int) -> None:
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)  # starts as the identity

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.proj(cond).chunk(2, dim=-1)
        return x * (1 + gamma[..., None, None]) + beta[..., None, None]


class BasicBlock(nn.Module):
    """ResNet basic block. GroupNorm instead of BatchNorm: batch statistics would differ between
    training windows, frozen-encoder stages and single-frame rollouts."""

    def __init__(self, cin: int, cout: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.norm1 = nn.GroupNorm(8, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.norm2 = nn.GroupNorm(8, cout)
        self.skip = (
            nn.Identity()
            if stride == 1 and cin == cout
            else nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.GroupNorm(8, cout))
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.relu(self.norm1(self.conv1(x)))
        return torch.relu(self.norm2(self.conv2(out)) + self.skip(x))


class SpatialSoftmax(nn.Module):
    """Per-keypoint softmax over the feature map -> expected (x, y) coordinates."""

    def __init__(self, channels: int, keypoints: int) -> None:
        super().__init__()
        self.keypoints = nn.Conv2d(channels, keypoints, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, _, h, w = x.shape
        attn = torch.softmax(self.keypoints(x).flatten(2), dim=-1)  # (N, K, H*W)
        ys = torch.linspace(-1, 1, h, device=x.device, dtype=attn.dtype)
        xs = torch.linspace(-1, 1, w, device=x.device, dtype=attn.dtype)
        grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
        ex = (attn * grid_x.flatten()).sum(-1)
        ey = (attn * grid_y.flatten()).sum(-1)
        return torch.cat([ex, ey], dim=-1)  # (N, 2K)


class ResNetFiLMEncoder(nn.Module):
    """ResNet-18 stem + stages 1-2 (64, 128 channels), FiLM after every block, spatial-softmax head.

    Args:
        image_shape: ``(H, W, C)`` of one frame (LIBERO: 128x128x3).
        task_emb_dim: width of the task embedding that conditions FiLM (0 disables FiLM).
        out_dim: width of the projected feature.
        keypoints: spatial-softmax keypoints.
    """

    def __init__(
        self,
        image_shape: tuple[int, int, int] = (128, 128, 3),
        task_emb_dim: int = 384,
        out_dim: int = 256,
        keypoints: int = 32,
    ) -> None:
        super().__init__()
        c = image_shape[2]
        self.stem = nn.Sequential(
            nn.Conv2d(c, 64, 7, 2, 3, bias=False), nn.GroupNorm(8, 64), nn.ReLU(), nn.MaxPool2d(3, 2, 1)
        )
        self.blocks = nn.ModuleList(
            [BasicBlock(64, 64), BasicBlock(64, 64), BasicBlock(64, 128, 2), BasicBlock(128, 128)]
        )
        self.films = (
            nn.ModuleList([FiLM(task_emb_dim, b.conv2.out_channels) for b in self.blocks])
            if task_emb_dim
            else None
        )
        self.head = SpatialSoftmax(128, keypoints)
        self.projection = nn.Sequential(nn.Linear(2 * keypoints, out_dim), nn.LayerNorm(out_dim))

    def forward(self, frames: torch.Tensor, task_emb: torch.Tensor | None = None) -> torch.Tensor:
        """``(N, H, W, C)`` uint8 frames (and ``(N, E)`` task embeddings) -> ``(N, out_dim)``."""
        x = self.stem(frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5)
        for i, block in enumerate(self.blocks):
            x = block(x)
            if self.films is not None and task_emb is not None:
                x = self.films[i](x, task_emb)
        return self.projection(self.head(x))
