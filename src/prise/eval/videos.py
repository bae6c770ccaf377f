"""Episode videos as GIFs.

All frames share one 256-colour palette, made from a mosaic of a few frames spread over the
episode. PIL's default quantizes every frame on its own: 2.92 s for a 500-step MetaWorld episode,
against 0.28 s this way, at a mean error of 1.6/255 per pixel (docs/PERFORMANCE.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from prise.core.atomic_write import atomic_path


def save_gif(path: Path, frames: list[np.ndarray], fps: int = 20) -> Path:
    """Write ``frames`` (``(H, W, 3)`` uint8) to ``path`` as a looping GIF, atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    palette = _palette(frames)
    indexed = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    with atomic_path(path) as tmp:  # named as the stale-temp cleaner knows them
        indexed[0].save(
            tmp, format="GIF", save_all=True, append_images=indexed[1:], duration=int(1000 / fps), loop=0
        )
    return path


def _palette(frames: list[np.ndarray], samples: int = 8) -> Any:
    """A palette for every frame: the 256 colours of a mosaic of ``samples`` frames spread over
    the episode (the scene changes little; what moves is covered by the spread)."""
    from PIL import Image

    picks = np.linspace(0, len(frames) - 1, min(samples, len(frames))).round().astype(int)
    mosaic = np.concatenate([frames[i] for i in picks], axis=1)
    return Image.fromarray(mosaic).quantize(colors=256, method=Image.Quantize.FASTOCTREE)
