"""Episode GIFs: every frame kept, in order, close to what the environment rendered, with one
palette shared by the frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from prise.eval.videos import save_gif


def _scene(t: int) -> np.ndarray:
    """A rendered-looking frame: a lit floor gradient, a red block that moves, a blue one that appears."""
    y, x = np.mgrid[0:84, 0:84]
    frame = np.stack([60 + x, 90 + y // 2, 120 + (x + y) // 4], axis=-1).astype(np.uint8)
    frame[30:40, 5 + t % 70 : 15 + t % 70] = (200, 30, 30)
    if t > 40:
        frame[60:70, 60:70] = (20, 40, 210)
    return frame


def test_a_gif_keeps_every_frame_close_to_the_render(tmp_path: Path) -> None:
    frames = [_scene(t) for t in range(80)]
    gif = Image.open(save_gif(tmp_path / "episode.gif", frames))
    assert gif.n_frames == len(frames) and gif.size == (84, 84) and gif.info["loop"] == 0
    for t in (0, 41, 79):  # the first frame, the blue block's first, the last
        gif.seek(t)
        shown = np.asarray(gif.convert("RGB")).astype(int)
        assert np.abs(shown - frames[t]).mean() < 4  # out of 255: the palette covers the episode
        assert tuple(shown[65, 65]) == (20, 40, 210) if t > 40 else tuple(shown[65, 65]) != (20, 40, 210)
