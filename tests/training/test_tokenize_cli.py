"""Stage II on its own: `prise tokenize` on a stage-I checkpoint, and a resumed run's vocabulary."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import VOCAB_KEY, PrisePretraining
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.cli.tokenize import main as tokenize_main
from prise.data.datamodule import DemoDataModule
from prise.policies.prise.skill_policy import SkillPolicy
from prise.training.callbacks.skill_tokenization import SkillTokenization
from prise.training.tracking.run_naming import STAGE1_CKPT
from tests.builders import quiet_trainer
from tests.conftest import STATE_TASKS


def test_prise_tokenize_writes_a_new_checkpoint_beside(stage1_run, capsys) -> None:
    trainer, _ = stage1_run
    ckpt = Path(trainer.log_dir) / "checkpoints" / STAGE1_CKPT
    before = ckpt.read_bytes()
    assert tokenize_main(["--ckpt_path", str(ckpt), "--vocab_size", "14", "--min_frequency", "2"]) == 0
    new = ckpt.with_name("prise_stage1-vocab14.ckpt")
    assert new.is_file() and ckpt.read_bytes() == before  # the user's checkpoint is untouched
    vocab = SkillTokenizer.from_dict(torch.load(new, weights_only=True)[VOCAB_KEY])
    assert len(vocab) == 14 and len(vocab) != len(
        SkillTokenizer.from_dict(torch.load(ckpt, weights_only=True)[VOCAB_KEY])
    )
    assert "14 tokens" in capsys.readouterr().out
    assert (Path(trainer.log_dir) / "skill_vocabulary-vocab14.json").is_file()
    # stage III reads the new vocabulary; a second run writes beside the first, never over it
    assert len(SkillPolicy(str(new), mode="multitask").tokenizer) == 14
    assert tokenize_main(["--ckpt_path", str(ckpt), "--vocab_size", "14", "--min_frequency", "2"]) == 0
    assert ckpt.with_name("prise_stage1-vocab14-1.ckpt").is_file()
    capsys.readouterr()
    # far more tokens asked than the corpus holds: made, and said
    assert tokenize_main(["--ckpt_path", str(ckpt), "--vocab_size", "1000000", "--min_frequency", "2"]) == 0
    out = capsys.readouterr()
    assert "stage I + II: " in out.out and "of 1000000 asked" in out.out
    assert "prise: warning: the vocabulary reached " in out.err and "of the 1000000 tokens asked" in out.err


def test_prise_tokenize_names_a_bad_checkpoint(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "x.ckpt"
    bad.write_text("not a checkpoint")
    assert tokenize_main(["--ckpt_path", str(bad), "--vocab_size", "20"]) == 1
    assert f"{bad}: not a readable checkpoint" in capsys.readouterr().err


def _fit(data: Path, root: Path, ckpt_path: str | None) -> pl.Trainer:
    pl.seed_everything(0)
    dm = DemoDataModule(
        data,
        STATE_TASKS,
        history=3,
        future=2,
        obs_keys={"state": "state"},
        batch_size=32,
        val_fraction=0.0,
        shift_pad=0,
        task_embedding="onehot",
    )
    spec = NetworkSpec(latent_dim=16, depth=1, heads=2, code_dim=8, decoder_hidden=32)
    trainer = quiet_trainer(
        root,
        max_steps=4,
        callbacks=[
            ModelCheckpoint(dirpath=root / "checkpoints", save_last=True),
            SkillTokenization(vocab_size=12, min_frequency=2),
        ],
    )
    trainer.fit(PrisePretraining(spec, data_spec=dm.data_spec), datamodule=dm, ckpt_path=ckpt_path)
    return trainer


def test_a_run_resumed_after_its_last_step_gets_its_vocabulary(state_data: Path, tmp_path: Path) -> None:
    _fit(state_data, tmp_path, None)
    stage1 = tmp_path / "checkpoints" / STAGE1_CKPT
    assert stage1.is_file()
    stage1.unlink()  # as if the run had been killed between its last step and stage II
    trainer = _fit(state_data, tmp_path, str(tmp_path / "checkpoints" / "last.ckpt"))
    assert trainer.global_step == 4 and stage1.is_file()
    assert torch.load(stage1, weights_only=True)[VOCAB_KEY] is not None
