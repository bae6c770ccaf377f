"""Per-dimension binning, the action tokens of RT-2 (Brohan et al., 2023) and OpenVLA (Kim et al.,
2024): each action dimension is cut into ``bins`` uniform bins between the pretraining actions'
1st and 99th percentiles (OpenVLA's range; values outside go to the edge bins), and a chunk of H
steps is ``H x A`` tokens, step by step, each dimension's bin index. The token ids are shared by
every dimension (as RT-2's and OpenVLA's 256 bins are); a token's position says which dimension
it is. A bin decodes to its centre.

A sequence that is not exactly ``H x A`` tokens (an autoregressive policy may stop early or run
on) is repaired: extra tokens are dropped, and missing ones repeat the last whole step's bins
(the middle bin where no step is whole). Such sequences count as malformed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from prise.actions.chunk_representation import ChunkRepresentation, DecodedChunks


class BinsRepresentation(ChunkRepresentation):
    """Uniform bins per action dimension; see the module docstring.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
        bins: bins per dimension (RT-2 and OpenVLA: 256).
        low: each dimension's lower edge, the 1st percentile (set by `fit`).
        high: each dimension's upper edge, the 99th percentile (set by `fit`).
    """

    name = "bins"

    def __init__(
        self,
        action_dim: int,
        horizon: int = 1,
        bins: int = 256,
        low: list[float] | None = None,
        high: list[float] | None = None,
    ) -> None:
        super().__init__(action_dim, horizon)
        if bins < 2:
            raise ValueError(f"bins must be >= 2, got {bins}")
        self.bins = int(bins)
        self.low = None if low is None else np.asarray(low, dtype=np.float64)
        self.high = None if high is None else np.asarray(high, dtype=np.float64)

    @property
    def vocab_size(self) -> int:
        return self.bins

    @property
    def max_tokens(self) -> int:
        return self.horizon * self.action_dim

    @property
    def fitted(self) -> bool:
        return self.low is not None

    def fit(self, chunks: np.ndarray, z: torch.Tensor | None = None) -> None:
        steps = self._check_chunks(chunks).reshape(-1, self.action_dim)
        if not len(steps):
            raise ValueError("bins need at least one chunk to fit")
        self.low, self.high = np.percentile(steps, 1, axis=0), np.percentile(steps, 99, axis=0)
        self.high = np.maximum(self.high, self.low + 1e-6)  # a constant dimension still has width

    def centres(self) -> np.ndarray:
        """``(bins, A)``: the action each bin of each dimension decodes to."""
        self._check_fitted()
        assert self.low is not None and self.high is not None
        width = (self.high - self.low) / self.bins
        return self.low + (np.arange(self.bins)[:, None] + 0.5) * width

    def encode(self, chunks: np.ndarray) -> list[list[int]]:
        self._check_fitted()
        assert self.low is not None and self.high is not None
        arr = self._check_chunks(chunks)
        scaled = (arr - self.low) / (self.high - self.low) * self.bins
        index = np.clip(np.floor(scaled), 0, self.bins - 1).astype(np.int64)
        return [row.reshape(-1).tolist() for row in index]  # step by step, dimension by dimension

    def decode(self, tokens: Sequence[Sequence[int]], z: torch.Tensor | None = None) -> DecodedChunks:
        centres = self.centres()
        n, a = self.horizon * self.action_dim, self.action_dim
        out = np.zeros((len(tokens), self.horizon, a))
        malformed = np.zeros(len(tokens), dtype=bool)
        for i, sequence in enumerate(tokens):
            valid = [int(t) for t in sequence if 0 <= int(t) < self.bins]
            malformed[i] = len(valid) != len(sequence) or len(valid) != n
            whole = min(len(valid), n) // a
            index = np.full((self.horizon, a), self.bins // 2, dtype=np.int64)
            if whole:
                index[:whole] = np.asarray(valid[: whole * a]).reshape(whole, a)
                index[whole:] = index[whole - 1]  # hold the last whole step
            out[i] = centres[index, np.arange(a)]
        return DecodedChunks(torch.as_tensor(out, dtype=torch.float32), torch.as_tensor(malformed))

    def state(self) -> dict[str, Any]:
        return {
            **super().state(),
            "bins": self.bins,
            "low": None if self.low is None else self.low.tolist(),
            "high": None if self.high is None else self.high.tolist(),
        }
