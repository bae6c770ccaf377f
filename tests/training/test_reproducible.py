"""The same command with the same seed on the same machine gives the same results.json: a tiny
stage I + II, a few-shot run and its rollouts, run twice through `prise fit`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from prise.training.tracking.run_naming import STAGE1_CKPT
from tests.conftest import STATE_TASKS

CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"


def _fit(args: list[str], cwd: Path) -> None:
    cmd = [str(Path(sys.executable).with_name("prise")), "fit", *args, "--trainer.enable_progress_bar=false"]
    env = {**os.environ, "WANDB_MODE": "offline"}
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-4000:]


def _pipeline(data: Path, root: Path) -> tuple[dict, dict]:
    root.mkdir()
    _fit(
        [
            "--config",
            str(CONFIGS / "pretrain_state.yaml"),
            "--trainer.max_epochs=null",
            "--trainer.max_steps=30",
            "--trainer.limit_val_batches=2",
            f"--data.init_args.data_dir={data}",
            "--data.init_args.batch_size=32",
            f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
            "--model.init_args.network.decoder_hidden=32",
        ],
        root,
    )
    (stage1,) = (root / "runs" / "metaworld_pretrain_state").glob(f"*/checkpoints/{STAGE1_CKPT}")
    rollouts = {
        "class_path": "prise.training.callbacks.rollout_evaluation.RolloutEvaluation",
        "init_args": {
            "episodes_per_task": 4,
            "every_n_steps": 10,
            "num_envs": 2,
            "max_steps": 60,
            "video": False,
        },
    }
    _fit(
        [
            "--config",
            str(CONFIGS / "fewshot_state.yaml"),
            "--trainer.max_steps=20",
            "--checkpoint.every_n_train_steps=10",
            f"--trainer.callbacks=[{json.dumps(rollouts)}]",
            f"--model.init_args.pretrained={stage1}",
            f"--data.init_args.data_dir={data}",
            f"--data.init_args.tasks=[{STATE_TASKS[0]}]",
        ],
        root,
    )
    (results,) = (root / "runs" / "metaworld_fewshot_state").glob("*/eval/results.json")
    vocab = json.loads((stage1.parent.parent / "skill_vocabulary.json").read_text())
    return json.loads(results.read_text()), vocab


@pytest.mark.slow
def test_same_command_same_results(state_data: Path, tmp_path: Path) -> None:
    first, vocab1 = _pipeline(state_data, tmp_path / "a")
    second, vocab2 = _pipeline(state_data, tmp_path / "b")
    assert vocab1 == vocab2
    assert [e["step"] for e in first["evaluations"] if e["source"] == "fit"] == [10, 20]
    assert first == second
