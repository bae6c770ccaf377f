"""The pretraining demos behind a stage-I checkpoint: a representation that learns from data
(per-dimension bins, FAST's BPE, ...) is fitted on them, never on the few-shot demos."""

from __future__ import annotations

from typing import Any

from prise.actions.prise.stage1_record import load_stage1_checkpoint
from prise.data.checkpoint_data import datamodule_of


def pretraining_episodes(record: dict[str, Any]) -> Any:
    """The training episodes (``{"obs", "actions", "task_emb"}``) of a stage-I record's data."""
    path = record["path"]
    return datamodule_of(load_stage1_checkpoint(path), path).episodes("train")
