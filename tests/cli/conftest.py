"""The console tools' tests run `prise` in-process with wandb offline and quiet."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _offline_wandb(monkeypatch: pytest.MonkeyPatch) -> None:
    # offline, not "disabled": wandb keeps the first mode it saw for the whole process
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
