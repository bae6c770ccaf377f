"""Bad input never trains silently and never changes what the user made.

Each case runs the real command (`prise fit`, `prise-data`) in-process and asserts the exit code,
that the last line of the error names the culprit, and that no file the user had changed (hash
before and after). History across resume / validate / dry runs / failed starts is checked in
test_resume.py, test_self_contained.py, test_cli.py and test_tracking.py (docs/RELIABILITY.md).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from prise.cli.data import main as prise_data
from prise.cli.main import main as prise_main

CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"
TASK = "reach-v3"


def _hashes(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _prise(
    args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[int, str]:
    monkeypatch.setattr(sys, "argv", ["prise", *args])
    code = prise_main()
    lines = capsys.readouterr().err.strip().splitlines()
    return code, lines[-1] if lines else ""


def _edit(path: Path, fn: Callable[[h5py.File], None]) -> None:
    with h5py.File(path, "a") as f:
        fn(f)


def _set(key: str, demo: str, index: tuple[int, int], value: float) -> Callable[[h5py.File], None]:
    def edit(f: h5py.File) -> None:
        ds = f[f"data/{demo}/{key}"]
        arr = ds[()]
        arr[index] = value
        ds[...] = arr

    return edit


def _empty_demo(f: h5py.File) -> None:
    d = f["data/demo_2"]
    for key in ("actions", "obs/state", "obs/proprio", "rewards", "dones"):
        shape = (0, *d[key].shape[1:])
        del d[key]
        d.create_dataset(key, data=np.zeros(shape, dtype=np.float32))
    d.attrs["num_samples"] = 0


DATA_CASES = {
    "nan_action": (
        lambda p: _edit(p, _set("actions", "demo_1", (3, 0), np.nan)),
        "[demo_1/actions]: 1 NaN/inf",
    ),
    "inf_observation": (
        lambda p: _edit(p, _set("obs/state", "demo_0", (2, 5), np.inf)),
        "[demo_0/obs/state]: 1 NaN/inf",
    ),
    "zero_length_demo": (lambda p: _edit(p, _empty_demo), "[demo_2/actions]: shape (0, 4)"),
    "not_hdf5": (lambda p: p.write_bytes(os.urandom(4096)), "cannot be opened as HDF5"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:2048]), "cannot be opened as HDF5"),
}


@pytest.mark.parametrize("case", list(DATA_CASES))
def test_bad_demo_file_is_refused_by_fit(
    case: str,
    state_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    data = tmp_path / "data"
    data.mkdir()
    path = data / f"{TASK}_demo.hdf5"
    shutil.copy(state_data / path.name, path)
    mutate, expected = DATA_CASES[case]
    mutate(path)
    before = _hashes(data)
    code, last = _prise(
        [
            "fit",
            "--config",
            str(CONFIGS / "bc_state.yaml"),
            f"--data.init_args.data_dir={data}",
            f"--data.init_args.tasks=[{TASK}]",
            "--data.init_args.task_embedding=onehot",
            f"--trainer.default_root_dir={tmp_path / 'runs'}",
            "--trainer.max_steps=2",
        ],
        monkeypatch,
        capsys,
    )
    assert code == 1 and last.startswith("prise: error: ") and str(path) in last and expected in last, last
    assert _hashes(data) == before and not (tmp_path / "runs").exists()


def test_inspect_reports_a_zero_length_demo(
    state_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / f"{TASK}_demo.hdf5"
    shutil.copy(state_data / path.name, path)
    _edit(path, _empty_demo)
    assert prise_data(["inspect", str(path)]) == 1
    assert f"{path} [demo_2/actions]: 0 steps" in capsys.readouterr().err


PRETRAINED_CASES = {
    "missing": (lambda d: d / "nope.ckpt", "stage-I checkpoint not found: {p}"),
    "random_bytes": (
        lambda d: (d / "junk.ckpt").write_bytes(os.urandom(512)) and d / "junk.ckpt",
        "{p}: not a readable checkpoint",
    ),
    "directory": (lambda d: d, "{p}: a directory; expected a stage-I checkpoint file"),
}


@pytest.mark.parametrize("case", list(PRETRAINED_CASES))
def test_bad_pretrained_path_is_one_clear_line(
    case: str,
    state_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    make, expected = PRETRAINED_CASES[case]
    folder = tmp_path / "ckpts"
    folder.mkdir()
    pretrained = make(folder)
    before = _hashes(folder)
    code, last = _prise(
        [
            "fit",
            "--config",
            str(CONFIGS / "fewshot_state.yaml"),
            f"--data.init_args.data_dir={state_data}",
            f"--data.init_args.tasks=[{TASK}]",
            f"--model.init_args.pretrained={pretrained}",
            f"--trainer.default_root_dir={tmp_path / 'runs'}",
        ],
        monkeypatch,
        capsys,
    )
    assert code == 1 and last.startswith("prise: error: ") and expected.format(p=pretrained) in last, last
    assert _hashes(folder) == before and not (tmp_path / "runs").exists()


def test_non_finite_loss_stops_before_any_checkpoint_or_vocabulary(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "data"
    data.mkdir()
    path = data / f"{TASK}_demo.hdf5"
    shutil.copy(state_data / path.name, path)

    def huge(f: h5py.File) -> None:  # finite, but no network survives it
        for demo in ("demo_0", "demo_1", "demo_2"):
            f[f"data/{demo}/obs/state"][...] = 1e38

    _edit(path, huge)
    runs = tmp_path / "runs"
    code, last = _prise(
        [
            "fit",
            "--config",
            str(CONFIGS / "pretrain_state.yaml"),
            f"--data.init_args.data_dir={data}",
            f"--data.init_args.tasks=[{TASK}]",
            "--data.init_args.task_embedding=onehot",
            "--data.init_args.val_fraction=0",
            f"--trainer.default_root_dir={runs}",
            "--trainer.max_steps=3",
            "--trainer.logger.init_args.project=t",
        ],
        monkeypatch,
        capsys,
    )
    assert (
        code == 1 and "non-finite training loss" in last and "at step 0" in last and f"{TASK}/demo" in last
    ), last
    assert not list(runs.rglob("*.ckpt")) and not list(runs.rglob("skill_vocabulary*.json"))


def test_generator_never_replaces_other_settings_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d"
    assert prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(out)]) == 0
    before = _hashes(out)
    assert (
        prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--noise", "0.05", "--out", str(out)]) == 1
    )
    err = capsys.readouterr().err
    assert f"{TASK}_demo.hdf5" in err and "noise: file 0.0, asked 0.05" in err and "--overwrite" in err
    assert _hashes(out) == before  # untouched
    assert (
        prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(out)]) == 0
    )  # same settings: skip
    assert _hashes(out) == before
    assert (
        prise_data(
            [
                "metaworld",
                "--tasks",
                TASK,
                "--demos",
                "1",
                "--noise",
                "0.05",
                "--out",
                str(out),
                "--overwrite",
            ]
        )
        == 0
    )
    assert _hashes(out) != before


def test_dead_writers_temp_files_are_cleared(tmp_path: Path) -> None:
    from prise.sources.metaworld import GenerationConfig, generate

    out = tmp_path / "d"
    out.mkdir()
    dead = out / f".{TASK}_demo.hdf5.{2**22 + 12345}.tmp"  # no such process
    alive = out / f".other_demo.hdf5.{os.getpid()}.tmp"  # a live process: it may still be writing
    dead.write_bytes(b"half a file")
    alive.write_bytes(b"being written")
    generate([TASK], out, GenerationConfig(demos=1))
    assert not dead.exists() and alive.exists() and (out / f"{TASK}_demo.hdf5").is_file()
