"""Run names and folders, offline-first wandb, and the study's skip / resume decisions."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from prise.training.tracking.run_naming import RunName, run_folder, suite_of, task_set_label
from prise.training.tracking.wandb_logger import WandbRunLogger, resolve_mode


def test_run_names_say_method_suite_tasks_and_seed() -> None:
    metaworld = {"type": "metaworld", "env_name": "stick-pull-v3"}
    run = RunName("prise", suite_of([metaworld], "data/x"), task_set_label(["stick-pull-v3"]), 3)
    assert (run.name, run.group) == ("prise-metaworld-stick-pull-s3", "prise-metaworld-stick-pull")
    assert task_set_label(["mt45"]) == "mt45" and task_set_label(["a-v3", "b-v3", "c-v3"]) == "3tasks"
    libero = {"type": 1, "env_name": "Libero_Kitchen_Tabletop_Manipulation"}  # robosuite's env type
    assert suite_of([libero, libero], "data/libero_long") == "libero"
    assert suite_of([], "data/my_robot") == "my_robot"  # no env_args: the data folder's name


def _ran(folder: Path) -> None:
    folder.mkdir()
    (folder / "metrics.csv").write_text("step\n0\n")  # a run that trained


def test_a_new_run_never_reuses_a_folder_and_resume_takes_the_newest(tmp_path: Path) -> None:
    assert run_folder(tmp_path, "r", resume=False) == tmp_path / "r"
    assert run_folder(tmp_path, "r", resume=True) == tmp_path / "r"  # nothing to resume: a new one
    _ran(tmp_path / "r")
    assert run_folder(tmp_path, "r", resume=False) == tmp_path / "r-1"
    _ran(tmp_path / "r-1")
    assert run_folder(tmp_path, "r", resume=True) == tmp_path / "r-1"
    assert run_folder(tmp_path, "r", resume=False) == tmp_path / "r-2"


def test_a_resume_takes_the_newest_run_with_a_last_checkpoint(tmp_path: Path) -> None:
    _ran(tmp_path / "r")
    (tmp_path / "r" / "checkpoints").mkdir()
    (tmp_path / "r" / "checkpoints" / "last.ckpt").write_bytes(b"ckpt")
    (tmp_path / "r-1").mkdir()
    (tmp_path / "r-1" / "config.yaml").write_text("x: 1")  # a failed start after it
    assert run_folder(tmp_path, "r", resume=True) == tmp_path / "r"  # not the stub
    assert run_folder(tmp_path, "r", resume=False) == tmp_path / "r-1"  # the stub, taken over


def test_a_run_that_failed_at_its_start_does_not_move_the_next(tmp_path: Path) -> None:
    stub = tmp_path / "r"
    stub.mkdir()
    (stub / "config.yaml").write_text("x: 1")
    (stub / "wandb_id").write_text("abc")
    assert run_folder(tmp_path, "r", resume=False) == stub  # taken over: the next run keeps the name
    (stub / "checkpoints").mkdir()
    assert run_folder(tmp_path, "r", resume=False) == tmp_path / "r-1"  # a real run: never reused


def test_wandb_is_offline_unless_logged_in_or_asked(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.netrc
    monkeypatch.setenv("NETRC", str(tmp_path / "none"))
    assert resolve_mode("auto") == "offline"
    monkeypatch.setenv("WANDB_API_KEY", "x" * 40)
    assert resolve_mode("auto") == "online"
    monkeypatch.setenv("WANDB_MODE", "disabled")
    assert resolve_mode("auto") == "disabled" and resolve_mode("offline") == "offline"


def test_wandb_run_keeps_its_id_in_the_run_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    configured = WandbRunLogger(project="p", tags=["a"])
    first = configured.for_run("prise-metaworld-x-s0", "prise-metaworld-x", tmp_path / "run")
    again = WandbRunLogger(project="p").for_run(
        "prise-metaworld-x-s0", "g", tmp_path / "run"
    )  # a resumed run
    assert first.version == again.version == (tmp_path / "run" / "wandb_id").read_text()
    assert first.save_dir == str(tmp_path / "run") and first.name == "p" and first.tags == ["a"]
    other = configured.for_run("prise-metaworld-y-s0", "prise-metaworld-y", tmp_path / "run2")
    assert other.version != first.version
    assert "anonymous" not in first._wandb_init  # wandb warns at every run that it is ignored


def test_a_resumed_runs_metrics_have_one_row_per_step_and_lose_none(tmp_path: Path) -> None:
    from prise.training.tracking.csv_logger import RunCSVLogger

    killed = RunCSVLogger(tmp_path / "run", flush_logs_every_n_steps=1)
    for step in range(10):  # the killed run logged steps 0-9; its checkpoint was at step 5
        killed.log_metrics({"train/loss": float(step)}, step=step)
    killed.save()
    resumed = RunCSVLogger(tmp_path / "run", flush_logs_every_n_steps=1)
    for step in range(5, 8):
        resumed.log_metrics({"train/loss": 100.0 + step}, step=step)
    resumed.save()
    with (tmp_path / "run" / "metrics.csv").open() as f:
        rows = [(int(r["step"]), float(r["train/loss"])) for r in csv.DictReader(f)]
    assert rows == [(s, float(s)) for s in range(5)] + [(s, 100.0 + s) for s in range(5, 8)]
    with (tmp_path / "run" / "metrics.superseded.csv").open() as f:
        aside = [(int(r["step"]), float(r["train/loss"])) for r in csv.DictReader(f)]
    assert aside == [(s, float(s)) for s in range(5, 10)]  # the killed run's, kept beside


def test_a_run_folders_seed_is_read_back_only_for_its_own_group() -> None:
    run = RunName("pretrain", "metaworld", "mt45", 12)
    assert RunName.seed_in(run.name, run.group) == 12
    assert RunName.seed_in(f"{run.name}-1", run.group) == 12  # a later run of that name
    assert RunName.seed_in("pretrain-metaworld-mt45-snone", run.group) is None
    assert RunName.seed_in("prise-metaworld-mt45-s3", run.group) is None  # another group
