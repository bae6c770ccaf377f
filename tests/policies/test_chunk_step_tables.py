"""`ChunkStepTables`: the per-step latents and chunk tokens a token policy trains from are what each
training window gives, in the train and the val split, and training serves step-index batches
whenever the inputs are not augmented."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from prise.core.config_error import ConfigError
from prise.policies.chunk_tokens.policy import ChunkTokenPolicy
from tests.builders import chunk_token_policy, stage1_checkpoint, state_datamodule

H = 4
OPTIONS = {"fast": {"vocab_size": 256}, "rvq": {"fit_steps": 30}}


@pytest.mark.parametrize("representation", ["fast", "rvq"])
def test_the_tables_hold_what_each_window_gives(representation: str, stage1_run, pretrain_data: Path) -> None:
    policy = chunk_token_policy(stage1_run, representation, H, OPTIONS[representation])
    dm = state_datamodule(pretrain_data)
    policy.build_tables(dm)
    assert policy.tables is not None
    past_the_end = 0
    for loader in (dm.train_dataloader(), dm.val_dataloader()):
        for batch in loader:  # every window, including those that run past their episode's end
            flat = policy.tables.flat(batch)
            steps = {k: batch[k] for k in ("task_id", "episode", "step")}
            torch.testing.assert_close(
                policy.batch_latent(steps), policy.batch_latent(batch), atol=1e-5, rtol=0
            )
            tokens, lengths = policy.target_tokens(batch)
            cached, cached_lengths = policy.target_tokens(steps)
            assert torch.equal(cached_lengths, lengths) and torch.equal(cached, tokens)
            assert torch.equal(policy.tables.actions[flat], batch["actions"][:, 0].float())
            # the chunk a validation plan is scored against, and which of its steps count
            demo, valid = policy.demo_chunks(batch)
            cached_demo, cached_valid = policy.demo_chunks(steps)
            assert torch.equal(cached_valid, valid) and torch.equal(cached_demo[valid], demo[valid])
            past_the_end += int((~valid).sum())
    assert past_the_end > 0  # the masks were tested where they matter


def test_cached_latents_follow_the_augmentation(stage1_run, pretrain_data: Path) -> None:
    policy = ChunkTokenPolicy(
        stage1_checkpoint(stage1_run), representation="bins", horizon=H, representation_options={"bins": 16}
    )
    assert policy._caches(state_datamodule(pretrain_data, setup=False))  # state: never augmented

    class Augmented:
        augments = True

    assert not policy._caches(Augmented())
    policy.hparams.cache_latents = True
    with pytest.raises(ConfigError, match="cache_latents=true needs unaugmented inputs"):
        policy._caches(Augmented())
