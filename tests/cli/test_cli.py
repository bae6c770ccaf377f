"""The `prise` LightningCLI: a fast dev run in a subprocess, and the config reaching wandb."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from prise.cli.fit import cli_main
from tests.conftest import STATE_TASKS

ROOT = Path(__file__).parents[2]
CONFIG = ROOT / "configs" / "metaworld" / "pretrain_state.yaml"


def test_fast_dev_run_in_subprocess(state_data: Path, tmp_path: Path) -> None:
    prise = Path(sys.executable).with_name("prise")
    cmd = [
        str(prise),
        "fit",
        "--config",
        str(CONFIG),
        "--trainer.fast_dev_run=true",
        f"--data.init_args.data_dir={state_data}",
        f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
        "--data.init_args.val_fraction=0",  # no validation split: Lightning's empty-loader warning
    ]
    done = subprocess.run(
        cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300, env=os.environ.copy()
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "fast_dev_run" in done.stdout + done.stderr
    said = done.stdout + done.stderr  # Lightning's noise is dropped (prise.cli.known_noise)
    assert "litlogger" not in said and "is deprecated" not in said and "across ranks is zero" not in said
    # A dry run writes nothing: no checkpoint (Lightning's save_last is turned off for it), no
    # vocabulary, no results.
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert written == [], written


def test_help_documents_model_options(capsys) -> None:
    import pytest

    with pytest.raises(SystemExit):
        cli_main(["fit", "--model.help", "PrisePretraining"])
    out = capsys.readouterr().out
    assert "--model.network.num_codes" in out and "codebook size" in out.replace("\n", " ").replace("  ", " ")
    # every module's short name resolves, with its own options
    for name, option in (
        ("SkillPolicy", "--model.representation"),
        ("BCPolicy", "--model.freeze_encoder"),
        ("ActPolicy", "--model.chunk_size"),
    ):
        with pytest.raises(SystemExit):
            cli_main(["fit", "--model.help", name])
        assert option in capsys.readouterr().out, name


def test_resolved_config_goes_to_wandb(state_data: Path, tmp_path: Path, monkeypatch) -> None:
    import wandb

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.chdir(tmp_path)
    cli = cli_main(
        [
            "fit",
            "--config",
            str(CONFIG),
            "--trainer.max_steps=2",
            "--trainer.limit_val_batches=1",
            "--trainer.logger=lightning.pytorch.loggers.WandbLogger",
            f"--trainer.logger.save_dir={tmp_path}",
            "--trainer.logger.offline=true",
            "--trainer.logger.project=prise-test",
            f"--data.init_args.data_dir={state_data}",
            f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
            "--data.init_args.task_embedding=onehot",
            "--model.init_args.network.num_codes=7",
        ]
    )
    run = cli.trainer.logger.experiment
    config = dict(run.config)
    run_folder = Path(cli.trainer.logger.save_dir) / "prise-test" / run.id
    wandb.finish()
    assert config["model"]["init_args"]["network"]["num_codes"] == 7
    assert config["data"]["init_args"]["tasks"] == STATE_TASKS
    assert config["trainer"]["max_steps"] == 2 and config["trainer"]["callbacks"]
    # Stage-II artifacts sit beside Lightning's checkpoints in the wandb run's folder.
    assert (run_folder / "skill_vocabulary.json").exists() and (
        run_folder / "checkpoints" / "last.ckpt"
    ).exists()
    assert list(tmp_path.glob("wandb/offline-run-*/files/media/images/stage2/token_lengths_*.png"))


def test_prise_help_lists_every_subcommand(capsys) -> None:
    from prise.cli.main import SUBCOMMANDS, main

    assert main(["--help"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.startswith("  ")]
    assert {"fit", "validate", "test", "eval", "tokenize", "diagnose"} <= set(listed)
    assert set(SUBCOMMANDS) <= set(listed)


def test_predict_is_not_offered(capsys) -> None:
    """No module has a predict_step: `prise predict` is refused by name, and LightningCLI lacks it."""
    from prise.cli.fit import PriseCLI
    from prise.cli.main import main

    assert main(["predict", "--config", "x.yaml"]) == 2
    assert "unknown subcommand 'predict'" in capsys.readouterr().err
    assert set(PriseCLI.subcommands()) == {"fit", "validate", "test"}


def test_python_dash_m_prise_cli_is_the_prise_command() -> None:
    """torchrun and SLURM run `python -m prise.cli fit ...` (README): the same dispatcher."""
    out = subprocess.run([sys.executable, "-m", "prise.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "diagnose" in out.stdout
