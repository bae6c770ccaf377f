"""Episode videos as GIFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prise.core.atomic_write import atomic_path


def save_gif(path: Path, frames: list[np.ndarray], fps: int = 20) -> Path:
    """Write ``frames`` (``(H, W, 3)`` uint8) to ``path`` as a looping GIF, atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path) as tmp:  # named as the stale-temp cleaner knows them
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
        )
    return path
