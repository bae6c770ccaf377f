"""`prise-data inspect` rejects each kind of malformed file with a message naming file, demo and key."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from prise.cli.data import main as prise_data
from prise.data.demo_file import DemoFileError, inspect_demo_file
from tests.conftest import write_libero_file


def _break(path: Path, edit: Callable[[h5py.File], None]) -> Path:
    write_libero_file(path, lengths=[6, 7, 8])
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _replace(f: h5py.File, name: str, data: np.ndarray) -> None:
    del f[name]
    f.create_dataset(name, data=data)


CASES: dict[str, tuple[Callable[[h5py.File], None], str, str, str]] = {
    # case: (edit, demo, key, words expected in the message)
    "missing actions": (lambda f: f.__delitem__("data/demo_1/actions"), "demo_1", "actions", "missing key"),
    "missing obs key": (
        lambda f: f.__delitem__("data/demo_2/obs/joint_states"),
        "demo_2",
        "obs/joint_states",
        "missing key",
    ),
    "action width": (
        lambda f: _replace(f, "data/demo_1/actions", np.zeros((7, 6))),
        "demo_1",
        "actions",
        "expected 7",
    ),
    "obs width": (
        lambda f: _replace(f, "data/demo_2/obs/gripper_states", np.zeros((8, 3))),
        "demo_2",
        "obs/gripper_states",
        "expected (2,)",
    ),
    "length mismatch": (
        lambda f: _replace(f, "data/demo_0/obs/ee_pos", np.zeros((5, 3))),
        "demo_0",
        "obs/ee_pos",
        "expected 6",
    ),
    "reward length": (
        lambda f: _replace(f, "data/demo_2/rewards", np.zeros(3)),
        "demo_2",
        "rewards",
        "expected 8",
    ),
    "NaN in obs": (
        lambda f: f["data/demo_1/obs/joint_states"].__setitem__((2, 3), np.nan),
        "demo_1",
        "obs/joint_states",
        "NaN",
    ),
    "NaN in actions": (
        lambda f: f["data/demo_0/actions"].__setitem__((0, 0), np.nan),
        "demo_0",
        "actions",
        "NaN",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_malformed_file_names_file_demo_and_key(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    edit, demo, key, words = CASES[case]
    path = _break(tmp_path / "task_demo.hdf5", edit)
    with pytest.raises(DemoFileError) as info:
        inspect_demo_file(path)
    assert (info.value.demo, info.value.key) == (demo, key)
    assert words in str(info.value)
    assert prise_data(["inspect", str(path)]) == 1
    err = capsys.readouterr().err.replace("\n", "")
    assert str(path.name) in err and f"{demo}/{key}" in err and words in err


def test_not_hdf5_at_all(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "notes_demo.hdf5"
    path.write_text("these are not demonstrations")
    assert prise_data(["inspect", str(path)]) == 1
    err = capsys.readouterr().err
    assert "notes_demo.hdf5" in err and "not an HDF5 file" in err


def test_missing_data_group(tmp_path: Path) -> None:
    path = tmp_path / "empty_demo.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("something_else")
    with pytest.raises(DemoFileError, match=r"\[data\].*LIBERO's layout"):
        inspect_demo_file(path)


def test_one_bad_file_among_good_ones_fails_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write_libero_file(tmp_path / "good_demo.hdf5", lengths=[4])
    (tmp_path / "bad_demo.hdf5").write_bytes(b"\x00" * 64)
    assert prise_data(["inspect", str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert "1 valid, 1 invalid" in captured.out
    last = captured.err.strip().splitlines()[-1]  # the last line names the bad file, as in every tool
    assert last.startswith("prise: error: ") and "bad_demo.hdf5" in last
