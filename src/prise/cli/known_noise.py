"""Lines Lightning prints at every run that say nothing about the run, filtered out by message.

Each is matched exactly, so any other warning still shows:

- the tip to install litlogger (an advertisement, logged by ``rank_zero``);
- ``isinstance(treespec, LeafSpec) is deprecated``: Lightning 2.6's own ``_pytree`` builds a
  ``LeafSpec`` that torch 2.13 deprecates (no call of ours; goes when Lightning updates);
- ``Total length of `list` across ranks is zero``: our datamodule returns ``[]`` on purpose when
  every demo trains (``val_fraction=0``, the few-shot protocol), Lightning's documented way to
  skip validation.
"""

from __future__ import annotations

import logging
import warnings


class _DropAdvertising(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "litlogger" not in record.getMessage()


def quiet_known_noise() -> None:
    """Install the filters (idempotent)."""
    logger = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    if not any(isinstance(f, _DropAdvertising) for f in logger.filters):
        logger.addFilter(_DropAdvertising())
    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
    warnings.filterwarnings("ignore", message=r"Total length of `list` across ranks is zero")
