"""Evaluation videos: an mp4 per task holding every recorded episode's frames in order, close to
what the environment rendered, each frame labelled with the episode, its outcome and the step."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prise.core.video_file import VideoReader
from prise.envs.episode_runner import EpisodeResult
from prise.eval.videos import labelled, outcome, save_video


def _scene(t: int, size: int = 128) -> np.ndarray:
    """A rendered-looking frame: a lit floor gradient, a red block that moves, a blue one that appears."""
    y, x = np.mgrid[0:size, 0:size]
    frame = np.stack([60 + x // 2, 90 + y // 3, 120 + (x + y) // 5], axis=-1).astype(np.uint8)
    frame[60:75, 5 + t % 100 : 20 + t % 100] = (200, 30, 30)
    if t > 40:
        frame[95:110, 90:105] = (20, 40, 210)
    return frame


def test_a_video_holds_each_episode_labelled_and_close_to_the_render(tmp_path: Path) -> None:
    episodes = [
        EpisodeResult(True, 50, [_scene(t) for t in range(51)]),
        EpisodeResult(False, 80, [_scene(t) for t in range(81)]),
    ]
    path = save_video(tmp_path / "videos" / "reach-v3_step100.mp4", "reach-v3", episodes)
    assert not list(path.parent.glob(".*.tmp"))
    reader = VideoReader(path, fps=20)
    try:
        frames = reader.read(0.0, 51 + 81)
    finally:
        reader.close()
    assert frames.shape == (132, 128, 128, 3)  # every frame of both episodes, at the render's size
    for t, (episode, step) in ((0, (0, 0)), (50, (0, 50)), (51 + 41, (1, 41)), (131, (1, 80))):
        head = f"episode {episode}: {outcome(episodes[episode])}"
        expected = labelled(episodes[episode].frames[step], [head, f"reach-v3  step {step}"])
        scene = slice(30, None)  # below the label band: the scene itself
        assert np.abs(frames[t, scene].astype(int) - expected[scene]).mean() < 4
        assert np.abs(frames[t, :25].astype(int) - expected[:25]).mean() < 12  # the label, in place
        assert np.abs(frames[t, :25].astype(int) - episodes[episode].frames[step][:25]).mean() > 30
    assert outcome(episodes[0]) == "success, 50 steps" and outcome(episodes[1]) == "failed, 80 steps"
