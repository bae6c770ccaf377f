"""Evaluation videos through `prise fit`: the first N episodes of a task in one labelled mp4 at
128 px for a state policy, logged to the wandb run as a video; more than the pool records is
refused before training."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from prise.cli.main import main as prise_main
from prise.core.video_file import VideoReader
from tests.builders import end_rollouts, fit_args

CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"


def _fit(data: Path, root: Path, rollouts: dict, monkeypatch: pytest.MonkeyPatch) -> int:
    args = fit_args(CONFIGS / "bc_state.yaml", data, root, f"--trainer.callbacks=[{json.dumps(rollouts)}]")
    monkeypatch.setattr(sys, "argv", ["prise", *args])
    return prise_main()


def test_the_first_episodes_go_into_one_labelled_video_logged_to_wandb(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    rollouts = end_rollouts(
        max_steps=15, video=True, video_episodes=2, video_every_n_evals=1, test_episodes_per_task=0
    )
    assert _fit(state_data, tmp_path / "runs", rollouts, monkeypatch) == 0
    (run,) = (tmp_path / "runs").iterdir()
    (video,) = (run / "eval" / "videos").glob("reach-v3_step2.mp4")
    evaluation = json.loads((run / "eval" / "results.json").read_text())["evaluations"][-1]
    lengths = (
        evaluation["tasks"]["reach-v3"]["mean_length"] * 2
    )  # both episodes: a first frame, then a step each
    reader = VideoReader(video, fps=20)
    try:
        frames = reader.read(0.0, int(lengths) + 2)
        with pytest.raises(ValueError, match="too few frames"):
            reader.read((lengths + 2) / 20, 1)  # nothing after the two episodes
    finally:
        reader.close()
    assert frames.shape[1:] == (128, 128, 3)
    logged = list(run.glob("wandb/offline-run-*/files/media/videos/eval/video/*.mp4"))
    assert len(logged) == 1 and logged[0].stat().st_size > 0


def test_more_recorded_episodes_than_environments_is_refused(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    rollouts = end_rollouts(video=True, video_episodes=3)  # 2 environments
    assert _fit(state_data, tmp_path / "runs", rollouts, monkeypatch) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "video_episodes=3 exceeds num_envs=2" in last and not list(tmp_path.rglob("*.ckpt"))
