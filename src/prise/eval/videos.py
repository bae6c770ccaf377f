"""Evaluation videos as mp4 (H.264 through PyAV, `core/video_file.py`): one file per task and
evaluation, the recorded episodes one after another, each frame labelled with the task, the
episode, the step and how the episode ended, so a video says what happened without results.json.

MP4 replaced the earlier GIFs: GIFs quantize to 256 colours and were 84-px first episodes only;
H.264 at crf 18 keeps the frames within a few grey levels (yuv420p, the format every player and
wandb plays).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from prise.core.video_file import VideoWriter
from prise.envs.episode_runner import EpisodeResult


@lru_cache(maxsize=8)
def _font(size: int) -> Any:
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def labelled(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """``frame`` with ``lines`` written on a dark band across its top."""
    from PIL import Image, ImageDraw

    height, width = frame.shape[:2]
    size = max(9, height // 14)
    while size > 6 and max(_font(size).getlength(line) for line in lines) > width - 4:
        size -= 1  # small frames: a smaller font rather than a cut-off label
    image = Image.fromarray(np.ascontiguousarray(frame))
    draw = ImageDraw.Draw(image)
    band = (size + 2) * len(lines) + 2
    draw.rectangle((0, 0, frame.shape[1], band), fill=(0, 0, 0))
    for i, line in enumerate(lines):
        draw.text((2, 1 + i * (size + 2)), line, fill=(255, 255, 255), font=_font(size))
    return np.asarray(image)


def outcome(result: EpisodeResult) -> str:
    """How an episode ended, as its label says it."""
    return f"{'success' if result.success else 'failed'}, {result.length} steps"


def save_video(path: Path, task: str, episodes: Sequence[EpisodeResult], fps: float = 20) -> Path:
    """Write the recorded ``episodes`` of ``task`` to ``path`` (mp4), labelled, atomically."""
    with VideoWriter(path, fps) as writer:
        for k, result in enumerate(episodes):
            head = f"episode {k}: {outcome(result)}"
            frames = [labelled(f, [head, f"{task}  step {t}"]) for t, f in enumerate(result.frames)]
            writer.add(np.stack(frames))
    return path
