"""Checkpoints written so that a full disk or a kill never leaves a truncated one, and a checkpoint
that cannot be read is named, with the intact ones beside it.

Lightning's own writer stages the file in ``$TMPDIR`` and moves it (fsspec's local transaction):
across filesystems that move copies over the old file, so a full disk truncates the only
``last.ckpt``. Here the temp file is the checkpoint's hidden sibling (`atomic_path`), synced, then
renamed: the old file stays whole until the new one is.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO

from prise.core.atomic_write import FileWriteError, atomic_path, write_failure
from prise.core.phase_clock import RUN_CLOCK
from prise.training.checkpoint_file import unreadable_checkpoint


def _is_local(path: str | Path) -> bool:
    return "://" not in str(path) or str(path).startswith("file://")


class AtomicCheckpointIO(TorchCheckpointIO):
    """`TorchCheckpointIO` with atomic local writes (temp file beside the checkpoint, fsync,
    rename) and one-line errors for unreadable checkpoints. Remote paths keep Lightning's writer."""

    def save_checkpoint(
        self, checkpoint: dict[str, Any], path: Any, storage_options: Any | None = None
    ) -> None:
        with RUN_CLOCK.measure("checkpoints"):
            RUN_CLOCK.count("checkpoints")
            self._save(checkpoint, path, storage_options)

    def _save(self, checkpoint: dict[str, Any], path: Any, storage_options: Any | None) -> None:
        if storage_options is not None or not _is_local(path):
            super().save_checkpoint(checkpoint, path, storage_options)
            return
        path = Path(str(path).removeprefix("file://"))
        try:
            with atomic_path(path) as tmp, tmp.open("wb") as f:
                torch.save(checkpoint, f)
                f.flush()
                os.fsync(f.fileno())
        except FileWriteError:  # a full disk, a quota, a read-only folder: said by atomic_path
            raise
        except OSError as err:  # any other failed write of a checkpoint is said the same way
            raise write_failure(path, err) from err

    def load_checkpoint(
        self,
        path: Any,
        map_location: Callable | None = lambda storage, loc: storage,
        weights_only: bool | None = None,
    ) -> dict[str, Any]:
        try:
            return super().load_checkpoint(path, map_location=map_location, weights_only=weights_only)
        except FileNotFoundError:
            raise
        except Exception as err:  # torch raises several types for a truncated or foreign file
            if not _is_local(path):
                raise
            raise unreadable_checkpoint(Path(path), err) from err
