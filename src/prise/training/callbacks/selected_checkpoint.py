"""`SelectedCheckpoint`: the weights the validation evaluations pick, kept for scoring on test episodes.

The paper reports the best of its 10 evaluations, picked and reported on the same episodes: the
maximum of 10 noisy estimates, biased upwards (about +11 points for 40 binomial episodes at 50%).
Here the training's evaluations play validation episodes and only pick; the picked weights and the
final ones are then scored on test episodes (`RolloutEvaluation`). The picked weights live in
memory and in the callback's checkpoint state, so a resumed run picks as an unbroken one would.
"""

from __future__ import annotations

from typing import Any

import torch


class SelectedCheckpoint:
    """The best validation evaluation so far (the earliest among equals) and its weights (on CPU)."""

    def __init__(self) -> None:
        self.step: int | None = None
        self.epoch: int | None = None
        self.mean_success = float("-inf")
        self.weights: dict[str, torch.Tensor] | None = None

    def offer(self, module: torch.nn.Module, epoch: int, step: int, mean_success: float) -> bool:
        """Keep ``module``'s weights when ``mean_success`` beats the best so far; ``True`` if kept."""
        if mean_success <= self.mean_success:
            return False
        self.step, self.epoch, self.mean_success = step, epoch, mean_success
        self.weights = {k: v.detach().to("cpu", copy=True) for k, v in module.state_dict().items()}
        return True

    def state_dict(self) -> dict[str, Any]:
        keep = ("step", "epoch", "mean_success", "weights")
        return {k: getattr(self, k) for k in keep}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.step, self.epoch = state.get("step"), state.get("epoch")
        self.mean_success = float(state.get("mean_success", float("-inf")))
        self.weights = state.get("weights")
