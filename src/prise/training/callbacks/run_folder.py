"""Where a run's artifacts go, shared by every callback that writes files."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
from lightning.pytorch.loggers import CSVLogger


def run_dir(trainer: pl.Trainer) -> Path:
    """A run's folder, the parent of Lightning's ``checkpoints/``: the CSV logger's ``log_dir``
    (`prise` points it at the run folder), else the first logger's, else ``default_root_dir``.

    Not ``trainer.log_dir``: that broadcasts across DDP ranks and would hang a rank-0-only caller.
    """
    csv = next((lg for lg in trainer.loggers if isinstance(lg, CSVLogger)), None)
    if csv is not None:
        return Path(csv.log_dir)
    if not trainer.loggers:
        return Path(trainer.default_root_dir)
    logger = trainer.loggers[0]
    version = logger.version if isinstance(logger.version, str) else f"version_{logger.version}"
    return Path(logger.save_dir or trainer.default_root_dir) / str(logger.name) / version
