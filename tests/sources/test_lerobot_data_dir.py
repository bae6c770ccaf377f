"""A LeRobotDataset as the datamodule's ``data_dir``: the same windows as the demo files it came
from, converted once into a cache keyed by the set's files (an edit converts again, a failed
conversion leaves no cache and names the file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prise.core.video_file import VideoFileError
from prise.data.datamodule import DemoDataModule
from prise.sources.lerobot.conversion import export_folder
from tests.cli.test_bad_inputs import CONFIGS, _prise
from tests.conftest import STATE_TASKS
from tests.sources.test_lerobot import LENGTHS, _write_v30


def _datamodule(data_dir: Path, tasks: list[str]) -> DemoDataModule:
    dm = DemoDataModule(data_dir, tasks, history=2, future=1, val_fraction=0.34, task_embedding="onehot")
    dm.prepare_data()
    dm.setup()
    return dm


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("PRISE_CACHE_DIR", str(folder))
    return folder


def test_a_lerobot_folder_gives_the_windows_of_its_demo_files(
    state_data: Path, tmp_path: Path, cache: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    exported = tmp_path / "lerobot"
    export_folder(state_data, exported, episodes_per_file=2)
    ours, theirs = _datamodule(state_data, STATE_TASKS), _datamodule(exported, STATE_TASKS)
    assert "converting it once" in capsys.readouterr().err
    assert theirs.task_names == ours.task_names and theirs.data_dir == exported  # the user's path is kept
    assert theirs.train_episodes == ours.train_episodes and theirs.val_episodes == ours.val_episodes
    for split in ("train", "val"):
        a, b = ours.windows(split), theirs.windows(split)
        assert len(a) == len(b) > 0
        batch_a, batch_b = a.__getitems__(range(len(a))), b.__getitems__(range(len(b)))
        assert np.array_equal(batch_a["actions"], batch_b["actions"])
        assert batch_a["obs"].keys() == batch_b["obs"].keys()
        for key in batch_a["obs"]:
            assert np.array_equal(batch_a["obs"][key], batch_b["obs"][key]), key
    for mine, imported in zip(ours.eval_tasks(), theirs.eval_tasks(), strict=True):  # rollouts work
        assert {k: v for k, v in imported.env_args.items() if k != "lerobot_import"} == mine.env_args
    _datamodule(exported, STATE_TASKS)  # a second run reads the cache
    assert "converting" not in capsys.readouterr().err
    assert len(list((cache / "lerobot").iterdir())) == 1 + 1  # the cache and its lock file


def test_an_edited_set_converts_again_and_a_broken_one_leaves_no_cache(tmp_path: Path, cache: Path) -> None:
    src = tmp_path / "set"
    _write_v30(src)  # a foreign set: one MetaWorld task, one of no benchmark of ours
    dm = _datamodule(src, ["all"])
    assert dm.task_names == ["fold_the_towel", "reach-v3"]
    assert sorted(dm.readers[1].lengths.tolist() + dm.readers[0].lengths.tolist()) == sorted(LENGTHS)
    first = dm.demo_dir
    video = src / "videos" / "observation.images.wrist" / "chunk-000" / "file-000.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 3])
    with pytest.raises(VideoFileError, match=str(video)):
        _datamodule(src, ["all"])
    assert sorted(p.name for p in (cache / "lerobot").iterdir() if not p.name.endswith(".lock")) == [
        first.name
    ]  # the edit was seen (a new key), and its failed conversion left nothing, not even a temp folder


def test_fit_on_a_broken_set_ends_in_one_line_naming_the_file(
    tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "set"
    _write_v30(src)
    data = src / "data" / "chunk-000" / "file-000.parquet"
    data.write_bytes(b"not parquet")
    code, last = _prise(
        [
            "fit", "--config", str(CONFIGS / "bc_state.yaml"), f"--data.init_args.data_dir={src}",
            "--data.init_args.tasks=[all]", "--data.init_args.task_embedding=onehot",
            f"--trainer.default_root_dir={tmp_path / 'runs'}", "--trainer.max_steps=2",
        ],
        monkeypatch,
        capsys,
    )  # fmt: skip
    assert code == 1 and last.startswith("prise: error: ") and str(data) in last, last
    assert not (tmp_path / "runs").exists() and not [p for p in cache.rglob("*") if p.is_dir()][1:]


def test_a_layout_that_cannot_load_is_skipped_with_a_warning(
    state_data: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from importlib.metadata import EntryPoint

    from prise.data import folder_formats

    broken = EntryPoint("broken", "prise_no_such_module:FORMAT", folder_formats.ENTRY_POINTS)
    monkeypatch.setattr(folder_formats, "entry_points", lambda group: [broken])
    folder_formats.registered_formats.cache_clear()
    try:
        assert _datamodule(state_data, STATE_TASKS).task_names == STATE_TASKS  # our own files still train
    finally:
        folder_formats.registered_formats.cache_clear()
    assert (
        "data_dir layout 'broken' (prise_no_such_module:FORMAT) cannot be loaded" in capsys.readouterr().err
    )
