"""Random shift and colour jitter: one draw per window, shared by all its frames."""

from __future__ import annotations

import pytest
import torch

from prise.data.augmentation import WindowAugmentation


def _frames(b: int = 6, length: int = 5, h: int = 16, w: int = 16) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return torch.randint(0, 256, (b, length, h, w, 3), generator=g, dtype=torch.uint8)


def _find_shift(src: torch.Tensor, dst: torch.Tensor, pad: int) -> tuple[int, int] | None:
    """The (dy, dx) whose edge-padded crop of ``src`` equals ``dst`` (H, W, C), if any."""
    padded = torch.nn.functional.pad(src.permute(2, 0, 1).float()[None], (pad,) * 4, mode="replicate")[0]
    h, w = src.shape[:2]
    for dy in range(2 * pad + 1):
        for dx in range(2 * pad + 1):
            if torch.equal(padded[:, dy : dy + h, dx : dx + w].permute(1, 2, 0).to(src.dtype), dst):
                return dy, dx
    return None


def test_shift_is_shared_by_every_frame_of_a_window() -> None:
    x = _frames()
    y = WindowAugmentation(pad=3)(x, generator=torch.Generator().manual_seed(1))
    assert y.shape == x.shape and y.dtype == torch.uint8
    shifts = []
    for b in range(x.shape[0]):
        per_frame = {_find_shift(x[b, t], y[b, t], 3) for t in range(x.shape[1])}
        assert len(per_frame) == 1 and None not in per_frame  # one exact shift for the whole window
        shifts.append(per_frame.pop())
    assert len(set(shifts)) > 1  # windows draw their own shifts


def test_edges_are_replicated() -> None:
    x = _frames(b=64)
    y = WindowAugmentation(pad=4)(x, generator=torch.Generator().manual_seed(2))
    b = next(i for i in range(64) if _find_shift(x[i, 0], y[i, 0], 4) == (0, 0))
    # Crop at the padded corner = content moved 4 px down and right; the rim repeats the edge pixels.
    src, out = x[b, 0], y[b, 0]
    for r in range(5):
        assert torch.equal(out[r, 4:], src[0, :-4])  # top rim repeats the first row
    assert torch.equal(out[4:, :5], src[:-4, :1].expand(-1, 5, -1))  # left rim repeats the first column
    assert torch.equal(out[4:, 4:], src[:-4, :-4])


def test_color_jitter_is_shared_by_every_frame() -> None:
    x = torch.full((4, 3, 8, 8, 3), 100, dtype=torch.uint8)
    y = WindowAugmentation(pad=0, color_jitter=0.4)(x, generator=torch.Generator().manual_seed(3))
    for b in range(4):
        assert torch.unique(y[b]).numel() == 1  # constant frames stay constant, one factor per window
    assert torch.unique(y[:, 0, 0, 0, 0]).numel() > 1


def test_disabled_is_identity_and_bad_arguments_fail() -> None:
    x = _frames()
    assert torch.equal(WindowAugmentation(pad=0, color_jitter=0.0)(x), x)
    with pytest.raises(ValueError, match="pad"):
        WindowAugmentation(pad=-1)
    with pytest.raises(ValueError, match="expected frames"):
        WindowAugmentation()(x[0])
