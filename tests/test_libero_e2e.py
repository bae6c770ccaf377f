"""LIBERO end to end through `prise-study libero`, on files laid out as LIBERO writes them:
stage I + II on LIBERO-90 -> a multitask policy -> rollouts in the real LIBERO simulator with the
benchmark's init states, and the LIBERO-LONG 5-shot path (one policy per task) from the same
stage-I checkpoint; results.json, GIFs, success plots and both reports with the paper's column."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prise.cli.study import build_parser, main, plan_of
from prise.core.suites import DEMO_SUFFIX
from prise.experiments.plan import Plan
from prise.study.engine import run
from tests.conftest import write_libero_file

LIBERO90 = ["KITCHEN_SCENE10_close_the_top_drawer_of_the_cabinet", "KITCHEN_SCENE3_turn_on_the_stove"]
LIBERO10 = "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it"
TINY_NET = [
    "--model.init_args.network.latent_dim=16",
    "--model.init_args.network.depth=1",
    "--model.init_args.network.heads=2",
    "--model.init_args.network.decoder_hidden=32",
]
CPU = [
    "--trainer.accelerator=cpu",
    "--trainer.precision=32-true",  # the LIBERO configs' bf16-mixed is emulated on a CPU: 6x slower
    "--data.init_args.num_workers=0",
    "--data.init_args.pin_memory=false",
    "--data.init_args.batch_size=2",
    "--data.init_args.history=3",
    "--trainer.log_every_n_steps=1",
]


def _rollouts(every_n_steps: int, test_episodes: int | None = None) -> str:
    init = {
        "test_episodes_per_task": test_episodes,  # None: as many as the validation episodes
        "episodes_per_task": 1,
        "every_n_epochs": 0,
        "every_n_steps": every_n_steps,
        "num_envs": 1,
        "workers": 1,
        "max_steps": 12,
        "video": True,
    }
    return "--trainer.callbacks=" + json.dumps(
        [{"class_path": "prise.training.callbacks.rollout_evaluation.RolloutEvaluation", "init_args": init}]
    )


def _libero_download(root: Path) -> Path:
    for task in LIBERO90:
        write_libero_file(root / "libero_90" / f"{task}{DEMO_SUFFIX}", lengths=[30, 31, 32])
    write_libero_file(root / "libero_10" / f"{LIBERO10}{DEMO_SUFFIX}", lengths=[30, 31, 32, 33, 34, 35])
    return root


ROOT = Path(__file__).parents[1]


def _tiny_plan(data: Path, root: Path) -> Plan:
    """The study of PRISE on one LIBERO-LONG task, at tiny sizes on the CPU."""
    args = ["libero", "--data_dir", str(data), "--root", str(root), "--tasks", LIBERO10, "--methods", "prise"]
    plan = plan_of(build_parser().parse_args(args), ROOT)
    plan.extra = {
        "pretrain": [
            *CPU,
            *TINY_NET,
            "--trainer.max_steps=6",
            "--trainer.val_check_interval=3",
            "--trainer.limit_val_batches=1",
            "--checkpoint.every_n_train_steps=3",
            "--data.init_args.val_fraction=0.34",
        ],
        # the multitask run skips test scoring: LIBERO builds a pool per task, each evaluation twice more
        "multitask": [*CPU, "--trainer.max_epochs=1", "--trainer.limit_train_batches=2", _rollouts(0, 0)],
        "fewshot": [*CPU, "--trainer.max_steps=4", "--checkpoint.every_n_train_steps=2", _rollouts(2)],
    }
    return plan


@pytest.mark.slow
def test_both_libero_protocols_run_end_to_end(tmp_path: Path) -> None:
    data = _libero_download(tmp_path / "libero")
    runs = tmp_path / "runs"
    assert run(_tiny_plan(data, runs), processes=2) == 0
    stage1 = runs / "pretrain" / "pretrain-libero-libero_90-s0" / "checkpoints" / "prise_stage1.ckpt"
    assert stage1.is_file()
    multitask = runs / "multitask" / "prise-libero-libero_90-s0"
    results = json.loads((multitask / "eval" / "results.json").read_text())
    assert results["finished"] and set(results["evaluations"][-1]["tasks"]) == set(LIBERO90)
    assert all(t["episodes"] == 1 for t in results["evaluations"][-1]["tasks"].values())
    assert len(list((multitask / "eval" / "videos").glob("*.mp4"))) == 2
    assert (multitask / "plots" / "success_rate.png").is_file()
    fewshot = runs / "fewshot" / f"prise-libero-{LIBERO10}-s0"
    results = json.loads((fewshot / "eval" / "results.json").read_text())
    assert [e["step"] for e in results["evaluations"] if e["source"] == "fit"] == [2, 4]
    assert list(results["evaluations"][0]["tasks"]) == [LIBERO10]
    assert results["test_seed"] == 2000 and results["evaluations"][-1]["source"] == "test_final"
    reports = {}
    for name, paper in (("libero90", "54.2"), ("libero10", "52.7")):  # the paper's PRISE figures
        reports[name] = (runs / f"report_{name}.md").read_text()
        assert "| PRISE |" in reports[name] and paper in reports[name]
    # a second start finds every run finished, trains nothing, and remakes the same reports
    folders = sorted(p for p in runs.glob("*/*") if p.is_dir())
    assert run(_tiny_plan(data, runs)) == 0
    assert sorted(p for p in runs.glob("*/*") if p.is_dir()) == folders  # no new run folder
    assert {n: (runs / f"report_{n}.md").read_text() for n in reports} == reports


def test_dry_run_checks_the_data_and_lists_every_job(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    data = _libero_download(tmp_path / "libero")
    where = ["--data_dir", str(data), "--root", str(tmp_path / "runs")]
    args = ["libero", *where, "--tasks", LIBERO10, "--dry_run"]
    assert main(args, ROOT) == 0
    out = capfd.readouterr().out
    planned = [line.split("job=", 1)[1].strip() for line in out.splitlines() if "wildcards: job=" in line]
    # stage I, 3 multitask methods, 6 few-shot methods on the one task, the two reports
    assert len(planned) == 1 + 3 + 6 + 2
    assert planned.count("pretrain/pretrain-libero-libero_90-s0") == 1
    assert not any((tmp_path / "runs").glob("*/*-s0"))  # no run was started


def test_missing_libero_folders_name_the_download_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write_libero_file(tmp_path / "libero" / "libero_90" / f"{LIBERO90[0]}{DEMO_SUFFIX}", lengths=[5])
    # the earlier spellings (--data, Snakemake's --dry-run) work too
    assert main(["libero", "--data", str(tmp_path / "libero"), "--dry-run"], ROOT) == 1
    err = capsys.readouterr().err
    assert "libero_10: no LIBERO demo files" in err and "download_libero_datasets.py" in err
    (tmp_path / "libero" / "libero_10").mkdir()
    write_libero_file(tmp_path / "libero" / "libero_10" / f"{LIBERO10}{DEMO_SUFFIX}", lengths=[5])
    assert main(["libero", "--data", str(tmp_path / "libero"), "--dry_run"], ROOT) == 1  # 7 of the 8 missing
    assert "no demo file for ['LIVING_ROOM_SCENE2" in capsys.readouterr().err
