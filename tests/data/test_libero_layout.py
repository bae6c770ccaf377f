"""Real LIBERO files (laid out as LIBERO's writer does) load through the same reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prise.cli.data import main as prise_data
from prise.data.datamodule import DemoDataModule
from prise.data.demo_file import inspect_demo_file
from prise.data.demo_reader import DemoReader
from tests.conftest import LIBERO_FILE, LIBERO_LANG, libero_frame_pattern, write_libero_file

LIBERO_KEYS = {
    "agentview": "agentview_rgb",
    "eye_in_hand": "eye_in_hand_rgb",
    "proprio": ["gripper_states", "joint_states"],
}


def test_reader_on_libero_file(libero_dir: Path) -> None:
    path = libero_dir / "libero_90" / LIBERO_FILE
    r = DemoReader(path, obs_keys=LIBERO_KEYS)
    assert r.task == LIBERO_FILE.removesuffix("_demo.hdf5")
    assert r.language == LIBERO_LANG
    assert r.image_convention == "opengl" and r.image_keys == {"agentview", "eye_in_hand"}
    # demo_10 and demo_11 sort after demo_9, not after demo_1.
    assert r.demos[:3] == ["demo_0", "demo_1", "demo_2"] and r.demos[-2:] == ["demo_10", "demo_11"]
    assert list(r.lengths) == [20 + i for i in range(12)]
    assert r.action_dim == 7 and r.actions(0).dtype == np.float32
    frames = r.obs(3, "agentview", np.array([0, 5, 5, 22]))
    assert frames.shape == (4, 128, 128, 3) and frames.dtype == np.uint8
    # Stored upside down (OpenGL); read upright: the white bar is at the top again.
    for got, t in zip(frames, [0, 5, 5, 22], strict=True):
        np.testing.assert_array_equal(got, libero_frame_pattern(t))
    proprio = r.obs(3, "proprio")
    assert proprio.shape == (23, 9) and proprio.dtype == np.float32  # float64 on disk
    np.testing.assert_allclose(proprio[:, 2:], 3.0 + np.arange(23)[:, None] * np.ones((1, 7)))


def test_max_demos_takes_the_first_in_numeric_order(libero_dir: Path) -> None:
    r = DemoReader(libero_dir / "libero_90" / LIBERO_FILE, obs_keys={"proprio": "joint_states"}, max_demos=11)
    assert r.demos[-1] == "demo_10" and r.num_episodes == 11


def test_cached_images_equal_lazy_reads(libero_dir: Path) -> None:
    path = libero_dir / "libero_90" / LIBERO_FILE
    lazy = DemoReader(path, obs_keys=LIBERO_KEYS)
    cached = DemoReader(path, obs_keys=LIBERO_KEYS, cache_images=True)
    steps = np.array([0, 0, 1, 7])
    np.testing.assert_array_equal(lazy.obs(2, "eye_in_hand", steps), cached.obs(2, "eye_in_hand", steps))


def test_language_falls_back_to_file_name(tmp_path: Path) -> None:
    path = tmp_path / LIBERO_FILE
    write_libero_file(path, lengths=[5, 6], with_language=False)
    assert DemoReader(path).language == LIBERO_LANG


def test_inspect_libero_file(libero_dir: Path, capsys) -> None:
    s = inspect_demo_file(libero_dir / "libero_90" / LIBERO_FILE)
    assert s.num_demos == 12 and s.total_steps == sum(20 + i for i in range(12))
    assert s.obs["agentview_rgb"].shape == (128, 128, 3) and s.obs["joint_states"].dtype == "float64"
    assert prise_data(["inspect", str(libero_dir)]) == 0
    assert LIBERO_LANG in capsys.readouterr().out


def test_datamodule_resolves_libero_suite_folder(libero_dir: Path) -> None:
    dm = DemoDataModule(
        libero_dir,
        tasks=["libero_90"],
        obs_keys=LIBERO_KEYS,
        history=4,
        future=2,
        val_fraction=0.25,
        batch_size=8,
        task_embedding="onehot",
    )
    dm.setup("fit")
    assert dm.task_names == [LIBERO_FILE.removesuffix("_demo.hdf5")]
    assert dm.obs_shapes == {"agentview": (128, 128, 3), "eye_in_hand": (128, 128, 3), "proprio": (9,)}
    batch = next(iter(dm.train_dataloader()))
    assert batch["obs"]["agentview"].shape == (8, 6, 128, 128, 3)
    assert batch["obs"]["proprio"].shape == (8, 6, 9) and batch["actions"].shape == (8, 3, 7)


def test_flat_libero_folder_uses_the_benchmark_task_names(tmp_path: Path) -> None:
    """Files copied flat into data_dir are picked by LIBERO's own list of the suite's tasks."""
    import pytest
    from libero.libero import benchmark

    from prise.data.task_files import resolve_task_files

    names = benchmark.get_benchmark_dict()["libero_10"]().get_task_names()
    for name in names[:9]:
        write_libero_file(tmp_path / f"{name}_demo.hdf5", lengths=[3])
    with pytest.raises(FileNotFoundError, match=rf"1 demo file\(s\) not found.*{names[9]}_demo.hdf5"):
        resolve_task_files(["libero_10"], tmp_path)
    write_libero_file(tmp_path / f"{names[9]}_demo.hdf5", lengths=[3])
    files = resolve_task_files(["libero_10"], tmp_path)
    assert [f.name for f in files] == [f"{n}_demo.hdf5" for n in names]


def test_inspect_output_is_whole_lines_and_json(libero_dir: Path, tmp_path: Path, capsys) -> None:
    """Printed to a pipe, a long path and instruction stay on one line; --json gives one object per file."""
    import json

    from tests.conftest import LIBERO_FILE, LIBERO_LANG

    bad = tmp_path / "other" / "broken_demo.hdf5"
    bad.parent.mkdir()
    bad.write_bytes(b"not hdf5")
    assert prise_data(["inspect", str(libero_dir / "libero_90")]) == 0
    out = capsys.readouterr().out
    path_line = next(line for line in out.splitlines() if LIBERO_FILE in line)
    assert len(path_line) > 80 and path_line.strip().endswith(LIBERO_FILE)  # not wrapped at 80 columns
    assert any(f'instruction: "{LIBERO_LANG}"' in line for line in out.splitlines())
    assert prise_data(["inspect", "--json", str(libero_dir / "libero_90"), str(bad)]) == 1
    objects = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [o["valid"] for o in objects] == [True, False]
    assert objects[0]["language"] == LIBERO_LANG and objects[0]["num_demos"] == 12
    assert objects[0]["obs"]["agentview_rgb"]["shape"] == [128, 128, 3]
    assert str(bad) in objects[1]["error"]
