"""Shared fixtures: small generated MetaWorld datasets and a LIBERO-layout file built like LIBERO's."""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

STATE_TASKS = ["reach-v3", "drawer-close-v3"]


@pytest.fixture(scope="session", autouse=True)
def _cache_outside_home(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Caches (converted folders, fitted representations) go to a temp folder, never the home."""
    os.environ["PRISE_CACHE_DIR"] = str(tmp_path_factory.mktemp("prise_cache"))


@pytest.fixture(scope="session")
def state_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 tasks x 3 successful scripted demos, state observations."""
    from prise.sources.metaworld import GenerationConfig, generate

    out = tmp_path_factory.mktemp("mw_state")
    generate(STATE_TASKS, out, GenerationConfig(demos=3, obs="state", seed=0))
    return out


@pytest.fixture(scope="session")
def pixel_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 tasks x 2 demos with 84x84 corner frames, written by two worker processes."""
    from prise.sources.metaworld import GenerationConfig, generate

    out = tmp_path_factory.mktemp("mw_pixels")
    generate(STATE_TASKS, out, GenerationConfig(demos=2, obs="pixels", seed=0), workers=2)
    return out


LIBERO_FILE = "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it_demo.hdf5"
LIBERO_LANG = "turn on the stove and put the moka pot on it"


def libero_frame_pattern(t: int, size: int = 128) -> np.ndarray:
    """An upright test frame: a white bar in the top rows, brightness encoding the step."""
    img = np.full((size, size, 3), t % 200, dtype=np.uint8)
    img[:8] = 255
    return img


def write_libero_file(path: Path, lengths: list[int], with_language: bool = True) -> None:
    """Lay a file out as LIBERO's ``scripts/create_dataset.py`` does (robosuite's OpenGL images)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        grp = f.create_group("data")
        grp.attrs["env_name"] = "Libero_Kitchen_Tabletop_Manipulation"
        problem_info = {"problem_name": "libero_kitchen_tabletop_manipulation", "domain_name": "robosuite"}
        if with_language:
            problem_info["language_instruction"] = LIBERO_LANG
        grp.attrs["problem_info"] = json.dumps(problem_info)
        grp.attrs["macros_image_convention"] = "opengl"
        grp.attrs["env_args"] = json.dumps(
            {
                "type": 1,
                "env_name": "Libero_Kitchen_Tabletop_Manipulation",
                "env_kwargs": {"camera_heights": 128},
            }
        )
        grp.attrs["bddl_file_name"] = "libero/bddl_files/libero_90/KITCHEN_SCENE3_turn_on_the_stove.bddl"
        grp.attrs["bddl_file_content"] = "(define (problem LIBERO_Kitchen_Tabletop_Manipulation))"
        total = 0
        for i, n in enumerate(lengths):
            ep = grp.create_group(f"demo_{i}")
            obs = ep.create_group("obs")
            upright = np.stack([libero_frame_pattern(t) for t in range(n)])
            # robosuite's OpenGL frames are stored bottom row first.
            obs.create_dataset("agentview_rgb", data=upright[:, ::-1])
            obs.create_dataset("eye_in_hand_rgb", data=upright[:, ::-1])
            obs.create_dataset("gripper_states", data=rng.normal(size=(n, 2)))
            obs.create_dataset("joint_states", data=np.full((n, 7), float(i)) + np.arange(n)[:, None])
            obs.create_dataset("ee_states", data=rng.normal(size=(n, 6)))
            obs.create_dataset("ee_pos", data=rng.normal(size=(n, 3)))
            obs.create_dataset("ee_ori", data=rng.normal(size=(n, 3)))
            ep.create_dataset("actions", data=np.clip(rng.normal(size=(n, 7)), -1, 1))
            ep.create_dataset("states", data=rng.normal(size=(n, 79)))
            ep.create_dataset("robot_states", data=rng.normal(size=(n, 9)))
            ep.create_dataset("rewards", data=np.zeros(n, dtype=np.uint8))
            ep.create_dataset("dones", data=np.eye(1, n, n - 1, dtype=np.uint8)[0])
            ep.attrs["num_samples"] = n
            ep.attrs["model_file"] = "<mujoco/>"
            ep.attrs["init_state"] = rng.normal(size=79)
            total += n
        grp.attrs["num_demos"] = len(lengths)
        grp.attrs["total"] = total


@pytest.fixture()
def libero_dir(tmp_path: Path) -> Path:
    """A LIBERO-style download: ``libero_90/<task>_demo.hdf5`` with 12 demos (demo_0 .. demo_11)."""
    write_libero_file(tmp_path / "libero_90" / LIBERO_FILE, lengths=[20 + i for i in range(12)])
    return tmp_path


PRETRAIN_TASKS = ["reach-v3", "drawer-close-v3", "button-press-topdown-v3", "door-open-v3"]


@pytest.fixture(scope="session")
def pretrain_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 tasks x 6 noisy scripted demos (state), enough for stage I to learn something."""
    from prise.sources.metaworld import GenerationConfig, generate

    out = tmp_path_factory.mktemp("mw_pretrain")
    generate(PRETRAIN_TASKS, out, GenerationConfig(demos=6, obs="state", seed=1, noise=0.1))
    return out


@pytest.fixture(scope="session")
def stage1_run(pretrain_data: Path, tmp_path_factory: pytest.TempPathFactory):
    """A small stage-I + II run (300 steps) on `pretrain_data`: (trainer, module); its checkpoint
    is ``<trainer.log_dir>/checkpoints/prise_stage1.ckpt``."""
    import lightning.pytorch as pl
    from lightning.pytorch.loggers import CSVLogger

    from prise.actions.prise.network import NetworkSpec
    from prise.actions.prise.pretraining import PrisePretraining
    from prise.training.callbacks.code_usage_plot import CodeUsagePlot
    from prise.training.callbacks.skill_tokenization import SkillTokenization
    from tests.builders import quiet_trainer, state_datamodule

    root = tmp_path_factory.mktemp("pretrain_run")
    pl.seed_everything(0)
    dm = state_datamodule(pretrain_data, PRETRAIN_TASKS, setup=False, batch_size=64, max_demos_per_task=None)
    model = PrisePretraining(
        NetworkSpec(latent_dim=64, depth=1, heads=2, dropout=0.0, code_dim=16, decoder_hidden=64),
        lr=1e-3,
        data_spec=dm.data_spec,
    )
    trainer = quiet_trainer(
        root,
        max_steps=300,
        logger=CSVLogger(root, name="run"),
        log_every_n_steps=5,
        callbacks=[CodeUsagePlot(), SkillTokenization(vocab_size=40, min_frequency=2, max_token_length=10)],
    )
    trainer.fit(model, datamodule=dm)
    return trainer, model


@pytest.fixture(autouse=True)
def _finish_wandb_runs():
    """A wandb run that an in-process `prise` call leaves open would be reused by the next test's
    logger (wandb keeps one run per process); close it after each test."""
    yield
    import sys

    wandb = sys.modules.get("wandb")
    if wandb is not None and wandb.run is not None:
        wandb.finish()


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every test of the session's stage-I run is one pytest-xdist group (`make test` runs
    ``--dist loadgroup``), on one worker, so the run is trained once rather than once per worker.
    (Sorting the slow tests first was tried and measured slower on 2 cores: the tests that start
    processes of their own then ran side by side.)"""
    for item in items:
        if "stage1_run" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("stage1_run"))
