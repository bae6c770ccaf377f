"""What a stage-I checkpoint *is*, by content: its weights and its skill vocabulary.

Two runs share a stage I when they start from the same model, not when their checkpoint files are
byte-identical: a Lightning checkpoint also records its run folder (the checkpoint callback's
``dirpath``, ``best_model_path``) and the code's hyperparameter set, so a stage I retrained in
another folder, or saved by a later commit, has other bytes for the same weights. Measured on
2026-12-18: seed 7's stage I retrained here logged the archived run's 364 metrics rows digit for
digit (every loss, code usage and stage-II statistic), yet its file hash differs, the run folder
being ``...-s7-1`` beside the restored record ``...-s7``.

``sha256:<hex>`` over every ``state_dict`` entry (name, dtype, shape, bytes, in name order) and
the vocabulary's JSON (sorted keys): the same for the same model whatever folder or commit wrote it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch


def weights_hash(state_dict: Mapping[str, torch.Tensor], vocabulary: Any = None) -> str:
    """``sha256:<hex>`` of ``state_dict``'s tensors and ``vocabulary`` (any JSON value)."""
    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    digest.update(json.dumps(vocabulary, sort_keys=True).encode())
    return "sha256:" + digest.hexdigest()


def stage1_weights_hash(path: str | Path) -> str:
    """`weights_hash` of the stage-I checkpoint at ``path`` (its weights and ``skill_vocabulary``)."""
    checkpoint = torch.load(path, map_location="cpu", weights_only=False)  # our own file
    return weights_hash(checkpoint["state_dict"], checkpoint.get("skill_vocabulary"))
