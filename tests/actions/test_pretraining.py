"""Stage I learns on generated demos; stage II writes the vocabulary and puts it in the checkpoint."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import pytest
import torch

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import VOCAB_KEY, PrisePretraining
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.data.datamodule import DemoDataModule
from prise.training.callbacks.skill_tokenization import STAGE1_CKPT, VOCAB_FILE, SkillTokenization
from tests.builders import quiet_trainer
from tests.conftest import PRETRAIN_TASKS


def read_metrics(path: Path) -> dict[str, list[float]]:
    """Column -> the non-empty values of a CSVLogger metrics file."""
    cols: dict[str, list[float]] = {}
    with path.open() as f:
        for row in csv.DictReader(f):
            for k, v in row.items():
                if v not in ("", None):
                    cols.setdefault(k, []).append(float(v))
    return cols


@pytest.fixture(scope="module")
def trained(stage1_run: tuple[pl.Trainer, PrisePretraining]) -> tuple[pl.Trainer, PrisePretraining]:
    return stage1_run


def test_stage1_loss_falls_and_codes_are_used(trained: tuple[pl.Trainer, PrisePretraining]) -> None:
    trainer, model = trained
    metrics = read_metrics(Path(trainer.log_dir) / "metrics.csv")
    decode = metrics["train/loss_act_decode"]
    assert sum(decode[-3:]) < 0.6 * sum(decode[:3])
    dyn = metrics["train/loss_dyn"]
    assert sum(dyn[-3:]) < sum(dyn[:3])
    used = metrics["train/codes_used"]
    assert used[-1] >= 4  # of 10
    assert (Path(trainer.log_dir) / "plots" / "code_usage.png").stat().st_size > 1000


def test_stage2_writes_vocabulary_and_checkpoint(trained: tuple[pl.Trainer, PrisePretraining]) -> None:
    trainer, model = trained
    run = Path(trainer.log_dir)
    vocab = SkillTokenizer.load(run / VOCAB_FILE)
    assert vocab.num_codes == 10 and 10 < len(vocab) <= 40 and vocab.token_lengths.max() > 1
    stats = json.loads((run / "skill_vocabulary_stats.json").read_text())
    assert stats["trajectories"] == 24 and stats["compression_ratio"] > 1.0
    assert (run / "plots" / "token_lengths.png").exists()
    assert read_metrics(run / "metrics.csv")["stage2/vocab_size"][-1] == len(vocab)
    ckpt = torch.load(run / "checkpoints" / STAGE1_CKPT, map_location="cpu", weights_only=False)
    assert SkillTokenizer.from_dict(ckpt[VOCAB_KEY]).tokens == vocab.tokens
    # The checkpoint alone rebuilds the network and carries the vocabulary: enough for stage III.
    loaded = PrisePretraining.load_from_checkpoint(run / "checkpoints" / STAGE1_CKPT, map_location="cpu")
    assert loaded.skill_vocabulary is not None and loaded.model is not None
    for a, b in zip(loaded.model.state_dict().values(), model.model.state_dict().values(), strict=True):
        assert torch.equal(a.cpu(), b.cpu())


def test_stage2_codes_are_those_the_quantizer_gives(trained: tuple[pl.Trainer, PrisePretraining]) -> None:
    trainer, model = trained
    callback = next(c for c in trainer.callbacks if isinstance(c, SkillTokenization))
    corpus = callback.encode_corpus(trainer, model)
    assert len(corpus) == 24 and sum(len(c) for c in corpus) == sum(
        int(r.lengths.sum()) for r in trainer.datamodule.readers
    )
    counts = np.bincount(np.concatenate(corpus), minlength=10)
    assert callback.stats["codes_used"] == int((counts >= 0.01 * counts.sum()).sum()) >= 4


def test_runs_under_bf16_mixed(pretrain_data: Path, tmp_path: Path) -> None:
    pl.seed_everything(0)
    dm = DemoDataModule(
        pretrain_data,
        PRETRAIN_TASKS[:2],
        history=3,
        future=2,
        batch_size=16,
        val_fraction=0.0,
        task_embedding="onehot",
    )
    model = PrisePretraining(
        NetworkSpec(latent_dim=32, depth=1, heads=2, code_dim=8, decoder="gmm", decoder_hidden=64),
        beta=0.01,
        data_spec=dm.data_spec,
    )
    trainer = quiet_trainer(tmp_path, max_steps=3, precision="bf16-mixed", enable_checkpointing=False)
    trainer.fit(model, datamodule=dm)
    assert trainer.global_step == 3 and torch.isfinite(trainer.callback_metrics["train/loss"])
