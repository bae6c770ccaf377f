"""Reading a checkpoint file with an error that names it (torch raises several types, none of which
says which file was not a checkpoint)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch


class CheckpointFileError(ValueError):
    """A file given as a checkpoint that torch cannot read; the message names it."""


def load_checkpoint(path: Path) -> dict[str, Any]:
    """``torch.load`` of ``path`` (CPU, ``weights_only``: PRISE checkpoints hold plain types)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for files that are not checkpoints
        raise CheckpointFileError(
            f"{path}: not a readable checkpoint (torch.load failed with {type(err).__name__}); "
            "expected a .ckpt written by `prise fit`"
        ) from err


def unreadable_checkpoint(path: Path, err: BaseException) -> CheckpointFileError:
    """The error for a checkpoint torch cannot read (truncated by a full disk or a kill, or not a
    checkpoint), naming the intact-looking checkpoints beside it that could be resumed instead."""
    others = sorted(p.name for p in path.parent.glob("*.ckpt") if p != path)
    beside = f"; checkpoints beside it: {', '.join(others)} (pass one as --ckpt_path)" if others else ""
    return CheckpointFileError(
        f"{path}: not a readable checkpoint (torch.load failed with {type(err).__name__}; "
        f"truncated or not written by `prise fit`){beside}"
    )
