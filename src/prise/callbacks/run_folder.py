"""Where a run's artifacts go, shared by every callback that writes files."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl


def run_dir(trainer: pl.Trainer) -> Path:
    """A run's folder, the parent of Lightning's ``checkpoints/``: ``save_dir/name/version`` of the
    first logger (CSV: ``version_N``; wandb: the run id), else ``default_root_dir``."""
    if not trainer.loggers:
        return Path(trainer.default_root_dir)
    logger = trainer.loggers[0]
    version = logger.version if isinstance(logger.version, str) else f"version_{logger.version}"
    return Path(logger.save_dir or trainer.default_root_dir) / str(logger.name) / version
