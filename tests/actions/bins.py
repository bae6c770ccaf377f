"""A test-only second action representation, to prove the seam (`ActionRepresentation`): uniform
bins per action dimension between the pretraining actions' 1st and 99th percentiles (RT-2 style,
coarse). A step's code is the joint bin index of its action (``bins ** A`` codes), each code is
its own one-step token, and a code decodes to its bins' centres whatever the state. It has no
weights: few-shot training moves pi only, through the Eq. 6 expectation."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

from prise.actions.representation import ActionRepresentation
from prise.actions.skill_tokenizer import SkillTokenizer

CLASS_PATH = "tests.actions.bins.BinsRepresentation"


class BinsRepresentation(ActionRepresentation):
    """Per-dimension uniform bins; see the module docstring.

    Args:
        action_dim: ``A``.
        bins: bins per dimension.
        low: per-dimension lower edge (``None``: not fitted yet).
        high: per-dimension upper edge.
    """

    name = "bins"

    def __init__(
        self, action_dim: int, bins: int = 2, low: list[float] | None = None, high: list[float] | None = None
    ) -> None:
        super().__init__()
        self.action_dim, self.bins, self.fitted = action_dim, bins, low is not None
        self.register_buffer("low", torch.tensor(low if low is not None else [0.0] * action_dim))
        self.register_buffer("high", torch.tensor(high if high is not None else [1.0] * action_dim))
        self.vocabulary = SkillTokenizer.codes_only(bins**action_dim)

    @classmethod
    def build(
        cls, stage1: nn.Module, record: Mapping[str, Any], vocabulary: str, state: Mapping[str, Any] | None
    ) -> BinsRepresentation:
        return cls(int(record["data_spec"]["action_dim"]), **dict(state or {}))

    @property
    def needs_fit(self) -> bool:
        return not self.fitted

    def fit(self, episodes: Iterable[Mapping[str, Any]]) -> None:
        actions = torch.cat([torch.as_tensor(ep["actions"]) for ep in episodes]).double()
        self.low.copy_(torch.quantile(actions, 0.01, dim=0).float())
        self.high.copy_(torch.quantile(actions, 0.99, dim=0).float())
        self.fitted = True

    def state(self) -> dict[str, Any]:
        return {"bins": self.bins, "low": self.low.tolist(), "high": self.high.tolist()}

    def _digits(self, codes: torch.Tensor) -> torch.Tensor:
        powers = self.bins ** torch.arange(self.action_dim, device=codes.device)
        return (codes[..., None] // powers) % self.bins  # (..., A)

    def _centres(self, digits: torch.Tensor) -> torch.Tensor:
        return self.low + (digits.to(self.low.dtype) + 0.5) * (self.high - self.low) / self.bins

    def step_codes(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        scaled = (actions - self.low) / (self.high - self.low).clamp(min=1e-6) * self.bins
        digits = scaled.floor().long().clamp(0, self.bins - 1)
        powers = self.bins ** torch.arange(self.action_dim, device=actions.device)
        return (digits * powers).sum(-1)

    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        return self._centres(self._digits(codes))

    def code_losses(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        every = self._centres(self._digits(torch.arange(self.num_codes, device=actions.device)))  # (C, A)
        return (actions[..., None, :] - every).abs().sum(-1)


def codes_of(actions: np.ndarray, low: np.ndarray, high: np.ndarray, bins: int) -> np.ndarray:
    """The same codes in numpy, written out independently, for the tests to compare against."""
    out = np.zeros(len(actions), dtype=np.int64)
    for d in range(actions.shape[1]):
        digit = np.clip(np.floor((actions[:, d] - low[d]) / (high[d] - low[d]) * bins), 0, bins - 1)
        out += digit.astype(np.int64) * bins**d
    return out
