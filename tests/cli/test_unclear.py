"""Errors that were there but buried (30-100 lines, a Namespace dump, a double traceback) end in
one ``prise: error:`` line through `prise fit`, naming the option and what was expected, and
nothing is written (docs/RELIABILITY.md)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.builders import stage1_checkpoint
from tests.cli.test_bad_inputs import CONFIGS, TASK, _hashes

ROOT = Path(__file__).parents[2]


def _prise_fit(*args: str, cwd: Path) -> tuple[int, list[str]]:
    """`prise fit` as a user runs it (its own process: the stderr a user sees, tracebacks included)."""
    done = subprocess.run(
        [sys.executable, "-m", "prise.cli", "fit", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={
            "PATH": "/usr/bin:/bin",
            "WANDB_MODE": "offline",
            "WANDB_SILENT": "true",
            "PYTHONPATH": str(ROOT),
        },
    )
    return done.returncode, done.stderr.strip().splitlines()


def _bc(data: Path, *more: str) -> list[str]:
    return [
        "--config",
        str(CONFIGS / "bc_state.yaml"),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks=[{TASK}]",
        "--data.init_args.task_embedding=onehot",
        "--trainer.max_steps=2",
        *more,
    ]


@pytest.mark.parametrize(
    ("yaml", "expected"),
    [
        (
            "model.init_args.nonsense: 3",
            "model: Option 'nonsense' is not accepted (prise.policies.bc.policy.BCPolicy)",
        ),
        (
            "data.init_args.history: ten",
            "data.history: Expected a <class 'int'>. Got value: ten (prise.data.datamodule.DemoDataModule)",
        ),
    ],
    ids=["unknown_key", "wrong_type"],
)
def test_a_bad_key_or_value_is_one_line(yaml: str, expected: str, state_data: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"config: {CONFIGS / 'bc_state.yaml'}\n{yaml}\n")
    code, err = _prise_fit("--config", str(bad), f"--data.init_args.data_dir={state_data}", cwd=tmp_path)
    assert code == 2 and len(err) <= 3, err
    assert err[-1] == f"prise: error: {expected}; `prise fit --help` lists the options"
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("option", "expected"),
    [
        ("--data.init_args.batch_size=0", "data.init_args.batch_size=0: expected an integer >= 1"),
        ("--data.init_args.history=0", "data.init_args.history=0: expected an integer >= 1"),
        (
            "--data.init_args.val_fraction=1.0",
            "data.init_args.val_fraction=1.0: expected a fraction in [0, 1)",
        ),
        ("--trainer.max_steps=-5", "trainer.max_steps=-5: expected a step count >= 0 (or -1: no limit)"),
    ],
    ids=["batch_size", "history", "val_fraction", "max_steps"],
)
def test_values_that_cannot_work_are_refused_where_they_enter(
    option: str, expected: str, state_data: Path, tmp_path: Path
) -> None:
    before = _hashes(state_data)
    code, err = _prise_fit(*_bc(state_data, option), cwd=tmp_path)
    assert code == 1 and len(err) <= 3 and err[-1].startswith(f"prise: error: {expected}"), err
    assert _hashes(state_data) == before and not (tmp_path / "runs").exists()


def test_a_stage1_of_other_observations_is_one_line(stage1_run, pixel_data: Path, tmp_path: Path) -> None:
    code, err = _prise_fit(
        "--config",
        str(CONFIGS / "fewshot_state.yaml"),
        f"--data.init_args.data_dir={pixel_data}",
        f"--data.init_args.tasks=[{TASK}]",
        f"--model.init_args.pretrained={stage1_checkpoint(stage1_run)}",
        "--data.init_args.obs_keys={corner_rgb: corner_rgb, proprio: proprio}",
        cwd=tmp_path,
    )
    assert code == 1 and len(err) <= 3, err
    assert (
        err[-1].startswith("prise: error: the data does not match the stage-I checkpoint")
        and "obs_shapes" in err[-1]
    )


def test_the_generators_out_is_checked(tmp_path: Path, monkeypatch, capsys) -> None:
    from prise.cli.data import main as prise_data
    from prise.data.demo_file import DemoFileWriter

    taken = tmp_path / "notes.txt"
    taken.write_text("the user's file")
    assert prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(taken)]) == 2
    assert f"--out {taken}: is a file; expected a folder" in capsys.readouterr().err
    assert taken.read_text() == "the user's file"

    def read_only(self: DemoFileWriter) -> None:  # what a read-only folder gives a non-root user
        raise PermissionError(13, "Permission denied", str(self.tmp_path))

    monkeypatch.setattr(DemoFileWriter, "__enter__", read_only)
    out = tmp_path / "demos"
    assert prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("prise: error: --out ") and "cannot write (Permission denied)" in err
    assert not list(out.glob("*"))


def _widen(path: Path, demo: str, key: str) -> None:
    import h5py
    import numpy as np

    with h5py.File(path, "a") as f:
        group = f[f"data/{demo}"]
        wide = group[key][()]
        del group[key]
        group.create_dataset(key, data=np.concatenate([wide, wide[:, :3]], axis=1))


@pytest.mark.parametrize(
    ("where", "expected"),
    [
        ("inside", "reach-v3_demo.hdf5 [demo_1/obs/state]: width (42,); expected (39,) like the first demo"),
        (
            "inside_actions",
            "reach-v3_demo.hdf5 [demo_1/actions]: action width 7; expected 4 like the first demo",
        ),
        ("between", "drawer-close-v3_demo.hdf5 [obs/state]: observation 'state' of shape (42,), but"),
    ],
)
def test_widths_that_differ_name_the_file(
    where: str, expected: str, state_data: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    import shutil

    from tests.cli.test_bad_inputs import _prise

    data = tmp_path / "data"
    data.mkdir()
    for task in ("reach-v3", "drawer-close-v3"):
        shutil.copy(state_data / f"{task}_demo.hdf5", data)
    if where == "inside":
        _widen(data / "reach-v3_demo.hdf5", "demo_1", "obs/state")
    elif where == "inside_actions":
        _widen(data / "reach-v3_demo.hdf5", "demo_1", "actions")
    else:
        for demo in ("demo_0", "demo_1", "demo_2"):
            _widen(data / "drawer-close-v3_demo.hdf5", demo, "obs/state")
    before = _hashes(data)
    code, last = _prise(
        ["fit", *_bc(data), "--data.init_args.tasks=[reach-v3,drawer-close-v3]"],
        monkeypatch,
        capsys,
    )
    assert code == 1 and last.startswith("prise: error: ") and expected in last, last
    assert _hashes(data) == before


def test_every_tool_ends_an_error_the_same_way(tmp_path: Path, capsys) -> None:
    from prise.cli import data, diagnose, report, study, tokenize
    from prise.cli import eval as evaluate

    missing = str(tmp_path / "nope.ckpt")
    (tmp_path / "a_file").write_text("x")
    calls = {
        "prise eval": lambda: evaluate.main(["--ckpt_path", missing]),
        "prise tokenize": lambda: tokenize.main(["--ckpt_path", missing, "--vocab_size", "20"]),
        "prise diagnose": lambda: diagnose.main(["--ckpt_path", missing]),
        "prise-report": lambda: report.main([str(tmp_path / "no_runs")]),
        "prise-study": lambda: study.main(["quickstart", "--values", "3"], tmp_path),
        "prise-data": lambda: data.main(["metaworld", "--tasks", TASK, "--out", str(tmp_path / "a_file")]),
    }
    for tool, call in calls.items():
        code = call()
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert code in (1, 2) and last.startswith("prise: error: "), (tool, last)
