"""Stage II on its own: a skill vocabulary of another size from a finished (or stopped) stage-I
checkpoint, written beside it (``prise_stage1-vocab<N>.ckpt``, never over an existing file), with
``skill_vocabulary-vocab<N>.json`` and its stats in the run folder. `prise tokenize` is its command
line; a vocabulary-size ablation is one stage-I run and one `tokenize` per size."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from prise.actions.episode_codes import encode_episodes
from prise.actions.prise.pretraining import VOCAB_KEY, build_prise_model
from prise.actions.prise.stage1_record import load_stage1_checkpoint, stage1_of
from prise.core.atomic_write import atomic_path, free_path, write_text_atomic
from prise.data.checkpoint_data import datamodule_of
from prise.training.callbacks.skill_tokenization import SkillTokenization


def tokenize(
    ckpt_path: str | Path,
    vocab_size: int,
    min_frequency: int = 5,
    max_token_length: int = 20,
    data_dir: str | None = None,
    out: str | Path | None = None,
    device: str = "cpu",
) -> tuple[Path, dict[str, Any]]:
    """Build a vocabulary for a stage-I checkpoint; returns the new checkpoint's path and the stats."""
    path = Path(ckpt_path)
    checkpoint = load_stage1_checkpoint(path)
    record, weights = stage1_of(checkpoint, path)
    dm = datamodule_of(checkpoint, path, data_dir=data_dir)
    model = build_prise_model(record["network"], record["data_spec"])
    model.load_state_dict(weights)
    model.to(device)
    stage2 = SkillTokenization(vocab_size, min_frequency, max_token_length)
    corpus = [
        c
        for _, c, _ in encode_episodes(
            model, model, dm.episodes("train"), torch.device(device), "encoding trajectories"
        )
    ]
    tokenizer = stage2.build(corpus, model.quantizer.num_codes)
    stats = stage2.describe(tokenizer, corpus) | {
        "stage1_checkpoint": str(path),
        "min_frequency": min_frequency,
    }
    checkpoint[VOCAB_KEY] = tokenizer.to_dict()
    target = free_path(Path(out) if out else path.with_name(f"prise_stage1-vocab{vocab_size}.ckpt"))
    with atomic_path(target) as tmp:
        torch.save(checkpoint, tmp)
    run = path.parent.parent  # <run>/checkpoints/<file>
    tokenizer.save(free_path(run / f"skill_vocabulary-vocab{vocab_size}.json"))
    write_text_atomic(
        free_path(run / f"skill_vocabulary_stats-vocab{vocab_size}.json"), json.dumps(stats, indent=2)
    )
    return target, stats
