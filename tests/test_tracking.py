"""Run names and folders, offline-first wandb, and the study's skip / resume decisions."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.eval.results import Evaluation, ResultsFile, TaskResult
from prise.study import study
from prise.training.tracking.run_naming import RunName, run_folder, suite_of, task_set_label
from prise.training.tracking.wandb_logger import WandbRunLogger, resolve_mode


def test_run_names_say_method_suite_tasks_and_seed() -> None:
    run = RunName("prise", suite_of(["stick-pull-v3"], "data/x"), task_set_label(["stick-pull-v3"]), 3)
    assert (run.name, run.group) == ("prise-metaworld-stick-pull-s3", "prise-metaworld-stick-pull")
    assert task_set_label(["mt45"]) == "mt45" and task_set_label(["a-v3", "b-v3", "c-v3"]) == "3tasks"
    assert suite_of(["libero_90"], "data/libero") == "libero"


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


def test_study_skips_finished_runs_and_resumes_stopped_ones(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    commands: list[list[str]] = []

    def fake_run(cmd: list[str], log: Path | None = None, on_start=None) -> float:  # type: ignore[no-untyped-def]  # stands in for `prise fit`
        commands.append(cmd)
        run = tmp_path / "fewshot" / "prise-metaworld-stick-pull-s0"
        evaluation = Evaluation(0, 10, {"stick-pull-v3": TaskResult(0.5, 2, 1, 100.0)})
        ResultsFile("prise", 0, 2, 1000, finished=True, evaluations=[evaluation]).write(
            run / "eval" / "results.json"
        )
        return 1.0

    monkeypatch.setattr(study, "_run", fake_run)
    scale = study.Scale(root=str(tmp_path), data_dir="d", obs="state", pretrain_tasks=["mt45"], pretrain_demos=1,
                        fewshot_tasks=["stick-pull-v3"], pretrain_config="p.yaml",
                        methods=[study.Method("prise", "configs/metaworld/fewshot_state.yaml", True)])  # fmt: skip
    s = study.Study(scale)
    stopped = tmp_path / "fewshot" / "prise-metaworld-stick-pull-s0" / "checkpoints"
    stopped.mkdir(parents=True)
    (stopped / "last.ckpt").write_text("")
    s.fewshot_run(scale.methods[0], "stick-pull-v3", 0, tmp_path / "stage1.ckpt")
    assert len(commands) == 1 and "--ckpt_path=last" in commands[0]
    assert f"--model.init_args.pretrained={tmp_path / 'stage1.ckpt'}" in commands[0]
    assert f"--trainer.default_root_dir={tmp_path / 'fewshot'}" in commands[0]  # the run folder's parent
    s.fewshot_run(
        scale.methods[0], "stick-pull-v3", 0, tmp_path / "stage1.ckpt"
    )  # finished now: nothing runs
    assert len(commands) == 1
    with pytest.raises(ValueError, match="unknown methods"):
        study.Study(scale, methods=["act"])
