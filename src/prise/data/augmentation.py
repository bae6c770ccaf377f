"""Image augmentation for training windows: random shift (DrQ-style) and optional colour jitter.

Applied to whole batches on the training device, with one random draw per window that every
frame of that window shares, so the dynamics and history see a consistent scene
(Yarats et al., 2021, "Mastering Visual Continuous Control", random shift with edge padding).
"""

from __future__ import annotations

import torch
from torch import nn


class WindowAugmentation(nn.Module):
    """Random shift with edge padding, plus optional brightness/contrast jitter, per window.

    Args:
        pad: maximum shift in pixels (each window moves by up to ``pad`` in x and y, edges repeated).
            0 disables the shift. DrQ uses 4 for 84x84 frames.
        color_jitter: strength of brightness and contrast jitter (factors drawn from
            ``[1 - color_jitter, 1 + color_jitter]``); 0 disables it.
    """

    def __init__(self, pad: int = 4, color_jitter: float = 0.0) -> None:
        super().__init__()
        if pad < 0 or not 0.0 <= color_jitter < 1.0:
            raise ValueError(
                f"pad must be >= 0 and color_jitter in [0, 1), got pad={pad}, color_jitter={color_jitter}"
            )
        self.pad, self.color_jitter = pad, color_jitter

    def forward(self, frames: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Augment ``frames`` of shape ``(B, L, H, W, C)`` (uint8 or float); returns the same shape
        and dtype."""
        if frames.ndim != 5:
            raise ValueError(f"expected frames (B, L, H, W, C), got shape {tuple(frames.shape)}")
        out = frames
        if self.pad > 0:
            out = self._shift(out, generator)
        if self.color_jitter > 0:
            out = self._jitter(out, generator)
        return out

    def _shift(self, frames: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        b, length, h, w, c = frames.shape
        p = self.pad
        dev = frames.device
        # Replicate-padding needs float; integer offsets keep pixels exact, so the round trip is lossless.
        x = frames.permute(0, 1, 4, 2, 3).reshape(b, length * c, h, w).float()
        x = nn.functional.pad(x, (p, p, p, p), mode="replicate")
        dy = torch.randint(0, 2 * p + 1, (b,), device=dev, generator=generator)
        dx = torch.randint(0, 2 * p + 1, (b,), device=dev, generator=generator)
        rows = (torch.arange(h, device=dev)[None] + dy[:, None])[:, :, None]  # (B, H, 1)
        cols = (torch.arange(w, device=dev)[None] + dx[:, None])[:, None, :]  # (B, 1, W)
        shifted = x[torch.arange(b, device=dev)[:, None, None], :, rows, cols]  # (B, H, W, L*C)
        shifted = shifted.reshape(b, h, w, length, c).permute(0, 3, 1, 2, 4)
        return shifted.to(frames.dtype)

    def _jitter(self, frames: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        b = frames.shape[0]
        shape = (b, 1, 1, 1, 1)
        j = self.color_jitter
        brightness = 1 + (torch.rand(shape, device=frames.device, generator=generator) * 2 - 1) * j
        contrast = 1 + (torch.rand(shape, device=frames.device, generator=generator) * 2 - 1) * j
        x = frames.float()
        mean = x.mean(dim=(1, 2, 3, 4), keepdim=True)
        x = ((x - mean) * contrast + mean) * brightness
        if frames.dtype == torch.uint8:
            return x.round().clamp(0, 255).to(torch.uint8)
        return x.to(frames.dtype)
