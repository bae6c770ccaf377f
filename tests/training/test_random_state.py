"""`collect_random_state` / `set_random_state`: the numbers drawn after a restore are the ones
drawn after the save, from a file ``torch.load(weights_only=True)`` reads."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch

from prise.training.callbacks.random_state import collect_random_state, set_random_state


def _draw() -> tuple[list[float], list[float], list[float]]:
    return torch.rand(5).tolist(), np.random.rand(5).tolist(), [random.random() for _ in range(5)]


def test_restored_state_draws_the_same_numbers(tmp_path: Path) -> None:
    torch.manual_seed(3), np.random.seed(3), random.seed(3)
    _draw()
    np.random.randn()  # leaves a cached gaussian in numpy's state
    torch.save(collect_random_state(), tmp_path / "state.pt")
    after_save = _draw()
    torch.manual_seed(0), np.random.seed(0), random.seed(0)  # a fresh process seeds afresh
    assert _draw() != after_save
    set_random_state(torch.load(tmp_path / "state.pt", weights_only=True))
    assert _draw() == after_save
