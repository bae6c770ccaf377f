"""LIBERO end to end through `prise-study libero`, on files laid out as LIBERO writes them:
stage I + II on LIBERO-90 -> a multitask policy -> rollouts in the real LIBERO simulator with the
benchmark's init states, and the LIBERO-LONG 5-shot path (one policy per task) from the same
stage-I checkpoint; results.json, GIFs, success plots and both reports with the paper's column."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from prise.cli.study import main
from prise.core.suites import DEMO_SUFFIX
from prise.experiments.libero import LIBERO, LiberoScale
from prise.study.libero import LiberoStudy

from .conftest import write_libero_file

LIBERO90 = ["KITCHEN_SCENE10_close_the_top_drawer_of_the_cabinet", "KITCHEN_SCENE3_turn_on_the_stove"]
LIBERO10 = "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it"
TINY_NET = ["--model.init_args.network.latent_dim=16", "--model.init_args.network.depth=1",
            "--model.init_args.network.heads=2", "--model.init_args.network.decoder_hidden=32"]  # fmt: skip
CPU = ["--trainer.accelerator=cpu", "--data.init_args.num_workers=0", "--data.init_args.pin_memory=false",
       "--data.init_args.batch_size=2", "--data.init_args.history=3", "--trainer.log_every_n_steps=1"]  # fmt: skip


def _rollouts(every_n_steps: int) -> str:
    init = {"episodes_per_task": 1, "every_n_epochs": 0, "every_n_steps": every_n_steps, "num_envs": 1,
            "workers": 1, "max_steps": 12, "video": True}  # fmt: skip
    return "--trainer.callbacks=" + json.dumps(
        [{"class_path": "prise.training.callbacks.rollout_evaluation.RolloutEvaluation", "init_args": init}]
    )


def _libero_download(root: Path) -> Path:
    for task in LIBERO90:
        write_libero_file(root / "libero_90" / f"{task}{DEMO_SUFFIX}", lengths=[30, 31, 32])
    write_libero_file(root / "libero_10" / f"{LIBERO10}{DEMO_SUFFIX}", lengths=[30, 31, 32, 33, 34, 35])
    return root


def _tiny_scale(data: Path, root: Path) -> LiberoScale:
    extra = {
        "pretrain": [*CPU, *TINY_NET, "--trainer.max_steps=6", "--trainer.val_check_interval=3",
                     "--trainer.limit_val_batches=1", "--checkpoint.every_n_train_steps=3",
                     "--data.init_args.val_fraction=0.34"],
        "multitask": [*CPU, "--trainer.max_epochs=1", "--trainer.limit_train_batches=2", _rollouts(0)],
        "fewshot": [*CPU, "--trainer.max_steps=4", "--checkpoint.every_n_train_steps=2", _rollouts(2)],
    }  # fmt: skip
    return dataclasses.replace(LIBERO, data_dir=str(data), root=str(root), extra=extra)


@pytest.mark.slow
def test_both_libero_protocols_run_end_to_end(tmp_path: Path) -> None:
    data = _libero_download(tmp_path / "libero")
    study = LiberoStudy(_tiny_scale(data, tmp_path / "runs"), seeds=[0], tasks=[LIBERO10], methods=["prise"])
    text = study.run()
    runs = tmp_path / "runs"
    stage1 = runs / "pretrain" / "pretrain-libero-libero_90-s0" / "checkpoints" / "prise_stage1.ckpt"
    assert stage1.is_file()
    multitask = runs / "multitask" / "prise-libero-libero_90-s0"
    results = json.loads((multitask / "eval" / "results.json").read_text())
    assert results["finished"] and set(results["evaluations"][-1]["tasks"]) == set(LIBERO90)
    assert all(t["episodes"] == 1 for t in results["evaluations"][-1]["tasks"].values())
    assert len(list((multitask / "eval" / "videos").glob("*.gif"))) == 2
    assert (multitask / "plots" / "success_rate.png").is_file()
    fewshot = runs / "fewshot" / f"prise-libero-{LIBERO10}-s0"
    results = json.loads((fewshot / "eval" / "results.json").read_text())
    assert [e["step"] for e in results["evaluations"]] == [2, 4]  # best of the evaluations and final
    assert list(results["evaluations"][0]["tasks"]) == [LIBERO10]
    for name, paper in (("libero90", "54.2"), ("libero10", "52.7")):  # the paper's PRISE figures
        report = (runs / f"report_{name}.md").read_text()
        assert "| PRISE |" in report and paper in report and report.split("\n\n")[0] in text
    # a second run finds everything finished and starts nothing
    again = LiberoStudy(_tiny_scale(data, runs), seeds=[0], tasks=[LIBERO10], methods=["prise"]).run()
    assert again == text


def test_dry_run_checks_the_data_and_prints_every_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _libero_download(tmp_path / "libero")
    args = ["libero", "--data", str(data), "--root", str(tmp_path / "runs"), "--tasks", LIBERO10, "--dry-run"]
    assert main(args) == 0
    out = capsys.readouterr().out
    commands = [line for line in out.splitlines() if line.startswith("would run: prise fit")]
    # stage I, 3 multitask methods, 6 few-shot methods on the one task
    assert len(commands) == 1 + 3 + 6 and "dry run: 10 runs planned" in out
    assert sum("libero90_pretrain.yaml" in c for c in commands) == 1
    assert all("pretrain-libero-libero_90-s0/checkpoints/prise_stage1.ckpt" in c
               for c in commands if "pretrained=" in c)  # fmt: skip
    assert not (tmp_path / "runs").exists()  # nothing was started


def test_missing_libero_folders_name_the_download_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write_libero_file(tmp_path / "libero" / "libero_90" / f"{LIBERO90[0]}{DEMO_SUFFIX}", lengths=[5])
    assert main(["libero", "--data", str(tmp_path / "libero"), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert "libero_10: no LIBERO demo files" in err and "download_libero_datasets.py" in err
    (tmp_path / "libero" / "libero_10").mkdir()
    write_libero_file(tmp_path / "libero" / "libero_10" / f"{LIBERO10}{DEMO_SUFFIX}", lengths=[5])
    assert main(["libero", "--data", str(tmp_path / "libero"), "--dry-run"]) == 1  # 7 of the 8 missing
    assert "no demo file for ['LIVING_ROOM_SCENE2" in capsys.readouterr().err
