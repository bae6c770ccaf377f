"""The MetaWorld generator writes valid LIBERO-layout files with upright, non-black frames."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from prise.cli.data import main as prise_data
from prise.data.demo_file import inspect_demo_file
from prise.data.demo_reader import DemoReader
from prise.envs.metaworld import MetaWorldEnv
from prise.sources import metaworld as metaworld_generator
from prise.sources.metaworld import GenerationConfig, generate
from tests.conftest import STATE_TASKS


def test_state_files_are_valid(state_data: Path) -> None:
    for task in STATE_TASKS:
        s = inspect_demo_file(state_data / f"{task}_demo.hdf5")
        assert s.task == task and s.num_demos == 3
        assert s.obs["state"].shape == (39,) and s.obs["proprio"].shape == (8,)
        assert s.action_dim == 4 and -1.0 <= s.action_min <= s.action_max <= 1.0
        assert s.language and s.language != task
        assert s.env_args["env_name"] == task and s.env_args["generation"]["obs"] == "state"
        assert s.total_steps == sum(s.demo_lengths) and min(s.demo_lengths) > 1


def test_episodes_end_in_success(state_data: Path) -> None:
    """Only successful episodes are kept: replaying a stored episode's actions succeeds at its last step."""
    path = state_data / "reach-v3_demo.hdf5"
    with h5py.File(path) as f:
        demo = f["data/demo_0"]
        actions = demo["actions"][()]
        first_state = demo["obs/state"][0]
        dones = demo["dones"][()]
        variation, reset_seed = int(demo.attrs["variation"]), int(demo.attrs["reset_seed"])
        seed = f["data"].attrs["env_args"]
    assert dones[-1] == 1 and dones[:-1].sum() == 0
    import json

    env = MetaWorldEnv("reach-v3", seed=json.loads(seed)["env_kwargs"]["seed"])
    obs = env.reset(variation=variation, seed=reset_seed)
    np.testing.assert_allclose(obs["state"], first_state, atol=1e-6)
    successes = [env.step(a)[2] for a in actions]
    env.close()
    assert successes[-1] and not any(successes[:-1])


def test_proprio_is_reference_slice(state_data: Path) -> None:
    r = DemoReader(state_data / "reach-v3_demo.hdf5")
    state, proprio = r.obs(0, "state"), r.obs(0, "proprio")
    np.testing.assert_array_equal(proprio, np.concatenate([state[:, :4], state[:, 18:22]], axis=1))


def test_pixel_frames_upright_and_not_black(pixel_data: Path) -> None:
    for task in STATE_TASKS:
        path = pixel_data / f"{task}_demo.hdf5"
        s = inspect_demo_file(path)
        assert s.obs["corner_rgb"].shape == (84, 84, 3) and s.obs["corner_rgb"].dtype == "uint8"
        assert s.image_convention == "opencv"
        with h5py.File(path) as f:
            frames = f["data/demo_0/obs/corner_rgb"][()]
            variation, reset_seed = (
                int(f["data/demo_0"].attrs["variation"]),
                int(f["data/demo_0"].attrs["reset_seed"]),
            )
            import json

            seed = json.loads(f["data"].attrs["env_args"])["env_kwargs"]["seed"]
        assert frames.mean() > 30 and frames.std() > 20, "frames look black or blank"
        assert not np.array_equal(frames[0], frames[-1]), "the robot should move"
        # Same scene, same orientation: a fresh env reproduces the stored first frame...
        env = MetaWorldEnv(task, seed=seed, pixels=True)
        obs = env.reset(variation=variation, seed=reset_seed)
        assert np.abs(obs["corner_rgb"].astype(int) - frames[0].astype(int)).mean() < 2.0
        # ...and, turned the same way, the camera sees far things (the back wall) at the top and the
        # near table edge at the bottom: upright, not upside down.
        depth = env.depth()
        env.close()
        assert depth[:10].mean() > depth[-10:].mean()


def test_rerun_skips_complete_files(state_data: Path) -> None:
    before = {p.name: p.stat().st_mtime_ns for p in state_data.glob("*.hdf5")}
    results = generate(STATE_TASKS, state_data, GenerationConfig(demos=3, obs="state", seed=0))
    assert all(r.skipped for r in results)
    assert {p.name: p.stat().st_mtime_ns for p in state_data.glob("*.hdf5")} == before
    # Different settings are not "complete": asking for more demos regenerates.
    assert not metaworld_generator.is_complete(state_data / "reach-v3_demo.hdf5", GenerationConfig(demos=4))


def test_interrupted_generation_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = metaworld_generator._rollout
    calls = {"n": 0}

    def crash_on_second(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(metaworld_generator, "_rollout", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        generate(["reach-v3"], tmp_path, GenerationConfig(demos=2))
    assert list(tmp_path.iterdir()) == []


def test_failed_episodes_are_dropped_and_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Three steps are never enough to succeed: every episode fails and the task reports it.
    code = prise_data(
        ["metaworld", "--tasks", "reach", "--demos", "1", "--max_steps", "3", "--out", str(tmp_path)]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "reach-v3" in err and "0 of 1 demos succeeded" in err
    assert not list(tmp_path.glob("*.hdf5"))


def test_cli_generates_then_inspects(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = prise_data(
        ["metaworld", "--tasks", "reach-v3", "--demos", "2", "--noise", "0.05", "--out", str(tmp_path)]
    )
    assert code == 0
    assert "failed and were dropped" in capsys.readouterr().err
    assert prise_data(["inspect", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "reach-v3" in out and "2 demos" in out and "1 valid, 0 invalid" in out


def test_unknown_task_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert prise_data(["metaworld", "--tasks", "reach-v3,fly-to-moon", "--out", str(tmp_path)]) == 2
    assert "fly-to-moon" in capsys.readouterr().err
