"""Stage I + II under real DDP (2 CPU processes, gloo): the vocabulary is built once and lands in
the checkpoint that rank 0 writes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

from prise.callbacks.skill_tokenization import FINAL_CKPT, VOCAB_FILE
from prise.lit.pretraining import VOCAB_KEY
from prise.tokenizer import SkillTokenizer

from .conftest import STATE_TASKS

CONFIG = Path(__file__).parents[1] / "configs" / "metaworld" / "pretrain_state.yaml"


def test_pretraining_and_tokenization_under_ddp(state_data: Path, tmp_path: Path) -> None:
    prise = Path(sys.executable).with_name("prise")
    cmd = [
        str(prise), "fit", "--config", str(CONFIG),
        "--trainer.devices=2", "--trainer.strategy=ddp", "--trainer.max_steps=4", "--trainer.limit_val_batches=2",
        f"--trainer.logger.init_args.save_dir={tmp_path}", "--trainer.enable_progress_bar=false",
        f"--data.init_args.data_dir={state_data}", f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
        "--data.init_args.batch_size=32", "--data.init_args.task_embedding=onehot",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    assert (
        "distributed_backend=gloo" in done.stdout + done.stderr
        and "All distributed processes registered" in done.stderr
    )
    runs = list(tmp_path.glob("metaworld_pretrain_state/version_*"))
    assert len(runs) == 1  # one run folder: only rank 0 writes
    run = runs[0]
    vocab = SkillTokenizer.load(run / VOCAB_FILE)
    ckpt = torch.load(run / "checkpoints" / FINAL_CKPT, map_location="cpu", weights_only=False)
    assert ckpt[VOCAB_KEY]["tokens"] == [list(t) for t in vocab.tokens]
    assert ckpt["global_step"] == 4
    assert not list(run.rglob("*.tmp"))
