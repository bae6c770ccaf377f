"""Inputs that used to train or report without a word and wrongly: a file named for one task holding
another's demos, a task found twice, a task listed twice, a partial LIBERO suite, an impossible
success rate. Each is refused (or warned of) through the console tools (docs/RELIABILITY.md)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from prise.cli.data import main as prise_data
from prise.cli.main import main as prise_main
from prise.cli.report import main as prise_report
from prise.data.task_files import resolve_task_files
from tests.builders import fit_args
from tests.cli.test_bad_inputs import CONFIGS, TASK, _hashes, _prise
from tests.conftest import write_libero_file
from tests.report.test_report import _results


def _fit(data: Path, tasks: str, root: Path) -> list[str]:
    return fit_args(CONFIGS / "bc_state.yaml", data, root, tasks=tasks)


def test_a_file_named_for_another_task_is_refused(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "data"
    data.mkdir()
    wrong = data / "push-v3_demo.hdf5"
    shutil.copy(state_data / f"{TASK}_demo.hdf5", wrong)  # reach demos under push's name
    before = _hashes(data)
    code, last = _prise(_fit(data, "[push-v3]", tmp_path / "runs"), monkeypatch, capsys)
    assert code == 1 and last.startswith(f"prise: error: {wrong} [data.attrs[env_args].env_name]")
    assert "holds 'reach-v3' demos but is named for 'push-v3'" in last
    assert prise_data(["inspect", str(wrong)]) == 1
    assert "holds 'reach-v3' demos" in capsys.readouterr().err
    assert _hashes(data) == before and not (tmp_path / "runs").exists()


@pytest.mark.parametrize("case", ["two_files", "listed_twice"])
def test_a_task_found_or_named_twice_is_refused(
    case: str,
    state_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    data = tmp_path / "data"
    for sub in ("a", "b") if case == "two_files" else ("",):
        (data / sub).mkdir(parents=True, exist_ok=True)
        shutil.copy(state_data / f"{TASK}_demo.hdf5", data / sub / f"{TASK}_demo.hdf5")
    tasks = f"[{TASK}]" if case == "two_files" else f"[{TASK},drawer-close-v3,{TASK}]"
    if case == "listed_twice":
        shutil.copy(state_data / "drawer-close-v3_demo.hdf5", data)
    code, last = _prise(_fit(data, tasks, tmp_path / "runs"), monkeypatch, capsys)
    assert code == 1 and last.startswith("prise: error: ")
    if case == "two_files":
        assert f"task '{TASK}': 2 demo files" in last
        assert str(data / "a" / f"{TASK}_demo.hdf5") in last and str(data / "b" / f"{TASK}_demo.hdf5") in last
    else:
        assert f"tasks: {TASK} is named twice" in last


def test_a_partial_libero_suite_is_said(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    name = "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it_demo.hdf5"
    write_libero_file(tmp_path / "libero_10" / name, lengths=[5])
    # `prise fit` trains on the one file (0 steps here) and says so before it starts
    args = fit_args(
        CONFIGS.parent / "libero" / "libero90_bc.yaml",
        tmp_path,
        tmp_path / "runs",
        "--trainer.max_steps=0",
        "--trainer.callbacks=[]",
        "--trainer.precision=32-true",
        "--data.init_args.num_workers=0",
        tasks="[libero_10]",
    )
    monkeypatch.setattr(sys, "argv", ["prise", *args])
    assert prise_main() == 0
    warning = f"prise: warning: {tmp_path / 'libero_10'}: 1 of libero_10's 10 task files"
    assert warning in capsys.readouterr().err
    assert len(resolve_task_files(["libero_10"], tmp_path)) == 1  # said once, not at every call
    assert warning not in capsys.readouterr().err


def test_an_impossible_success_rate_is_refused_by_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _results(tmp_path / "a", "prise", 0, [{"t1-v3": 0.5}], episodes=2)
    path = tmp_path / "a" / "eval" / "results.json"
    data = json.loads(path.read_text())
    data["evaluations"][0]["tasks"]["t1-v3"] |= {"success_rate": 7.5, "successes": 0}
    path.write_text(json.dumps(data))
    assert prise_report([str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(path) in err and "tasks[t1-v3]: success_rate 7.5 for 0 of 2 episodes" in err
