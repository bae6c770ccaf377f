"""A pretraining killed midway continues with ``prise fit ... --ckpt_path last``: same run folder,
same step, callbacks' state restored, the vocabulary still built at the end, and the same losses and
weights as the run made without a stop."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from prise.actions.skill_tokenizer import SkillTokenizer
from prise.core.phase_clock import TIMING_FILE, read_segments
from prise.training.callbacks.skill_tokenization import STAGE1_CKPT, VOCAB_FILE
from tests.conftest import STATE_TASKS

CONFIG = Path(__file__).parents[2] / "configs" / "metaworld" / "pretrain_state.yaml"
EPOCHS = 12  # long enough to be killed at epoch 2 (the poll is every 0.2 s), short to resume


def _load(path: Path) -> dict | None:
    try:  # Lightning may be writing it right now
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception:  # noqa: BLE001
        return None


def _usage_history(ckpt: dict) -> list[dict]:
    (state,) = [v for k, v in ckpt["callbacks"].items() if k.startswith("CodeUsagePlot")]
    return state["history"]


@pytest.mark.slow
def test_killed_pretraining_resumes_where_it_stopped(state_data: Path, tmp_path: Path) -> None:
    csv_only = [
        {
            "class_path": "lightning.pytorch.loggers.CSVLogger",
            "init_args": {"save_dir": "runs", "flush_logs_every_n_steps": 1},
        }
    ]
    cmd = [
        str(Path(sys.executable).with_name("prise")),
        "fit",
        "--config",
        str(CONFIG),
        f"--trainer.max_epochs={EPOCHS}",
        "--trainer.max_time=null",
        "--trainer.log_every_n_steps=1",
        "--trainer.limit_val_batches=1",
        f"--trainer.logger={json.dumps(csv_only)}",  # CSV only: keep it lean
        f"--data.init_args.data_dir={state_data}",
        f"--data.init_args.tasks=[{','.join(STATE_TASKS)}]",
        "--data.init_args.batch_size=16",
        "--data.init_args.task_embedding=onehot",
        "--trainer.enable_progress_bar=false",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    run = tmp_path / "runs" / "metaworld_pretrain_state" / "pretrain-metaworld-reach+drawer-close-s0"
    last = run / "checkpoints" / "last.ckpt"

    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline, killed_at = time.time() + 300, None
    while time.time() < deadline and proc.poll() is None:
        ckpt = _load(last) if last.is_file() else None
        if ckpt is not None and ckpt["epoch"] >= 2:
            proc.send_signal(signal.SIGKILL)  # no clean shutdown: as if the machine went away
            killed_at = ckpt
            break
        time.sleep(0.2)
    proc.wait(timeout=60)
    assert killed_at is not None, "the run finished (or failed) before it could be killed"
    assert not (run / "checkpoints" / STAGE1_CKPT).exists()  # stage II never ran
    ckpt = _load(last)
    assert ckpt is not None
    stopped_step, stopped_epochs = ckpt["global_step"], len(_usage_history(ckpt))
    assert stopped_step > 0 and stopped_epochs >= 2
    with (run / "metrics.csv").open() as f:
        before = [r for r in csv.DictReader(f) if r.get("train/loss")]
    assert before  # rows of the killed run reached the file
    # the killed process's time up to its last checkpoint is in timing.json (written at each one)
    (killed,) = read_segments(run / TIMING_FILE)
    assert killed["ended"] == "checkpoint" and killed["counts"]["train_steps"] >= stopped_step
    assert killed["phases"]["training steps"] > 0

    done = subprocess.run(
        [*cmd, "--ckpt_path", "last"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-4000:]
    assert f"Restored all states from the checkpoint at {last}" in done.stderr
    assert [p.name for p in run.parent.iterdir()] == [run.name]  # resumed in place, no new folder

    final = _load(run / "checkpoints" / STAGE1_CKPT)
    assert final is not None and final["epoch"] == EPOCHS  # written after the last epoch
    history = _usage_history(final)  # callback state: the epochs before the kill are still there
    assert [h["epoch"] for h in history] == list(range(EPOCHS))
    assert history[:stopped_epochs] == _usage_history(ckpt)
    assert len(SkillTokenizer.load(run / VOCAB_FILE)) > 0
    # the resumed process adds its own segment after the killed one's, which stays
    timing = json.loads((run / TIMING_FILE).read_text())
    assert timing["segments"][0] == killed and len(timing["segments"]) == 2
    resumed = timing["segments"][1]
    assert (
        resumed["ended"] == "end" and resumed["counts"]["train_steps"] == final["global_step"] - stopped_step
    )
    assert timing["total"]["wall"] == pytest.approx(killed["wall"] + resumed["wall"], abs=0.01)

    with (run / "metrics.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r.get("train/loss")]

    # the killed run's rows up to its checkpoint are still there, first, and the resumed run's
    # follow them; the rows it logged after its checkpoint (steps the resumed run logs again) are
    # set aside in metrics.superseded.csv, not lost: one row per step
    def key(rs: list[dict]) -> list[tuple[str, str]]:
        return [(r["step"], r["train/loss"]) for r in rs]

    aside = run / "metrics.superseded.csv"
    superseded = [r for r in csv.DictReader(aside.open())] if aside.is_file() else []
    superseded = [r for r in superseded if r.get("train/loss")]
    kept = before[: len(before) - len(superseded)]
    assert key(kept + superseded) == key(before)  # every row of the killed run: kept or set aside
    assert key(rows[: len(kept)]) == key(kept) and len(rows) > len(kept)
    all_steps = [int(r["step"]) for r in rows]
    assert len(all_steps) == len(set(all_steps))  # one row per step
    steps = all_steps[len(kept) :]
    assert min(steps) >= stopped_step - 1  # the resumed run went on from its step
    assert max(steps) == final["global_step"] - 1

    # the same command run straight through, in its own folder: the resumed run is the same run
    # (the checkpoint carries the random state, so the epochs after the kill shuffle, drop out and
    # augment as the uninterrupted run's did), loss for loss and weight for weight
    straight_cwd = tmp_path / "straight"
    straight_cwd.mkdir()
    done = subprocess.run(cmd, cwd=straight_cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    straight = straight_cwd / run.relative_to(tmp_path)
    with (straight / "metrics.csv").open() as f:
        straight_rows = [r for r in csv.DictReader(f) if r.get("train/loss")]
    assert key(straight_rows) == key(rows)
    weights = _load(straight / "checkpoints" / STAGE1_CKPT)
    assert weights is not None
    differing = [k for k, v in final["state_dict"].items() if not torch.equal(v, weights["state_dict"][k])]
    assert not differing
