"""Every stage under real DDP (2 CPU processes, gloo): stage I + II build the vocabulary once and
rank 0 writes it into the checkpoint; the few-shot stage splits its rollouts across the ranks and
rank 0 writes the gathered results."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from prise.actions.prise.pretraining import VOCAB_KEY
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.training.callbacks.skill_tokenization import STAGE1_CKPT, VOCAB_FILE
from tests.conftest import STATE_TASKS

CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"
DDP = ["--trainer.devices=2", "--trainer.strategy=ddp", "--trainer.enable_progress_bar=false"]


def _prise_fit(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    cmd = [str(Path(sys.executable).with_name("prise")), "fit", *args, *DDP]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    assert "All distributed processes registered" in done.stderr
    return done


@pytest.mark.slow
def test_every_stage_under_ddp(state_data: Path, tmp_path: Path) -> None:
    _prise_fit(
        [
            "--config",
            str(CONFIGS / "pretrain_state.yaml"),
            "--trainer.max_steps=4",
            "--trainer.limit_val_batches=2",
            f"--data.init_args.data_dir={state_data}",
            f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
            "--data.init_args.batch_size=32",
            "--data.init_args.task_embedding=minilm",
        ],
        tmp_path,
    )
    runs = list((tmp_path / "runs" / "metaworld_pretrain_state").iterdir())
    assert [r.name for r in runs] == ["pretrain-metaworld-reach+drawer-close-s0"]  # only rank 0 writes
    run = runs[0]
    vocab = SkillTokenizer.load(run / VOCAB_FILE)
    ckpt = torch.load(run / "checkpoints" / STAGE1_CKPT, map_location="cpu", weights_only=False)
    assert ckpt[VOCAB_KEY]["tokens"] == [list(t) for t in vocab.tokens]
    assert ckpt["global_step"] == 4
    assert list((run / "wandb").glob("offline-run-*"))  # the wandb run, offline by default
    assert not list(run.rglob("*.tmp"))

    # Few-shot PRISE from that checkpoint: 3 episodes split over the 2 ranks (2 + 1), gathered.
    rollouts = {
        "class_path": "prise.training.callbacks.rollout_evaluation.RolloutEvaluation",
        "init_args": {
            "episodes_per_task": 3,
            "every_n_epochs": 0,
            "max_steps": 20,
            "workers": 0,
            "video": False,
        },
    }
    task = STATE_TASKS[0]
    _prise_fit(
        [
            "--config",
            str(CONFIGS / "fewshot_state.yaml"),
            "--trainer.max_steps=3",
            f"--trainer.callbacks=[{json.dumps(rollouts)}]",
            f"--model.init_args.pretrained={run / 'checkpoints' / STAGE1_CKPT}",
            f"--data.init_args.data_dir={state_data}",
            f"--data.init_args.tasks=[{task}]",
            "--data.init_args.batch_size=16",
            "--data.init_args.task_embedding=minilm",
        ],
        tmp_path,
    )
    (fewshot,) = (tmp_path / "runs" / "metaworld_fewshot_state").iterdir()
    assert fewshot.name == "prise-metaworld-reach-s0"
    results = json.loads((fewshot / "eval" / "results.json").read_text())
    (evaluation,) = [e for e in results["evaluations"] if e["source"] == "fit"]
    assert results["finished"] and evaluation["step"] == 3
    assert evaluation["tasks"][task]["episodes"] == 3  # both ranks' episodes, gathered
    assert 1 <= evaluation["tasks"][task]["mean_length"] <= 20
    metrics = (fewshot / "metrics.csv").read_text()
    assert "eval/mean_success" in metrics.splitlines()[0]
    assert (fewshot / "plots" / "success_rate.png").is_file()
