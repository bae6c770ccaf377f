"""FAST: frequency-space action tokens (Pertsch et al., "FAST: Efficient Action Tokenization for
Vision-Language-Action Models", 2025), the tokenizer of pi0-FAST.

A chunk of H actions is turned into its DCT-II (orthonormal) along time, per action dimension;
the coefficients are multiplied by ``scale`` and rounded to integers, flattened low frequencies
first across dimensions (coefficient 0 of every dimension, then coefficient 1, ...), and the
integer sequence is compressed with BPE learned on the pretraining chunks. Decoding inverts each
step. Where ours differs from the reference (`physical-intelligence/fast`):

- tokens are found by greedy longest match over the learned vocabulary (`SkillTokenizer.encode`,
  the machinery of PRISE's stage II) rather than by replaying BPE's merges; both are lossless,
  so decoding is the same concatenation;
- coefficients beyond the range seen in fitting are clipped to it (the reference clips only
  below);
- a sequence that does not hold exactly H x A coefficients is *repaired*, not zeroed: extra
  coefficients are dropped and missing ones, the highest frequencies, are taken as 0, so the
  chunk is the low-pass version of what was predicted. Such sequences are counted as malformed
  (the reference returns an all-zero chunk).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from scipy.fft import dct, idct

from prise.actions.chunk_representation import ChunkRepresentation, DecodedChunks
from prise.actions.skill_tokenizer import SkillTokenizer


class FastRepresentation(ChunkRepresentation):
    """FAST over H-step chunks; see the module docstring.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
        scale: multiplies the DCT coefficients before rounding (the reference's default: 10).
        vocab_size: BPE vocabulary size, the integer symbols included (the paper: 1,024).
        min_frequency: a pair must occur this often to be merged (the reference: 2).
        min_coefficient: the lowest rounded coefficient of the fitted chunks (set by `fit`).
        max_coefficient: the highest (set by `fit`).
        vocabulary: the learned BPE vocabulary (`SkillTokenizer.to_dict`; set by `fit`).
    """

    name = "fast"

    def __init__(
        self,
        action_dim: int,
        horizon: int = 10,
        scale: float = 10.0,
        vocab_size: int = 1024,
        min_frequency: int = 2,
        min_coefficient: int | None = None,
        max_coefficient: int | None = None,
        vocabulary: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(action_dim, horizon)
        if scale <= 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        self.scale, self._vocab_size, self.min_frequency = float(scale), int(vocab_size), int(min_frequency)
        self.min_coefficient, self.max_coefficient = min_coefficient, max_coefficient
        self.tokenizer = SkillTokenizer.from_dict(vocabulary) if vocabulary is not None else None

    @property
    def vocab_size(self) -> int:
        return len(self.tokenizer) if self.tokenizer is not None else self._vocab_size

    @property
    def max_tokens(self) -> int:
        return self.horizon * self.action_dim  # every token holds at least one coefficient

    @property
    def fitted(self) -> bool:
        return self.tokenizer is not None

    def coefficients(self, chunks: np.ndarray) -> np.ndarray:
        """The rounded, scaled DCT coefficients ``(N, H * A)`` of chunks, low frequencies first."""
        arr = self._check_chunks(chunks)
        q = np.around(dct(arr, type=2, axis=1, norm="ortho") * self.scale).astype(np.int64)
        return q.reshape(len(arr), -1)  # (N, H, A) row-major: frequency-major across dimensions

    def fit(self, chunks: np.ndarray, z: torch.Tensor | None = None) -> None:
        q = self.coefficients(chunks)
        if q.size == 0:
            raise ValueError("FAST needs at least one chunk to fit")
        lo, hi = int(q.min()), int(q.max())
        symbols = hi - lo + 1
        if symbols > self._vocab_size:
            raise ValueError(
                f"FAST: the rounded coefficients span {symbols} values (scale {self.scale}), more than "
                f"vocab_size {self._vocab_size}: raise vocab_size or lower scale"
            )
        self.min_coefficient, self.max_coefficient = lo, hi
        self.tokenizer = SkillTokenizer.train(
            (row - lo for row in q),
            num_codes=symbols,
            vocab_size=self._vocab_size,
            min_frequency=self.min_frequency,
            max_token_length=self.max_tokens,
        )

    def encode(self, chunks: np.ndarray) -> list[list[int]]:
        self._check_fitted()
        assert self.tokenizer is not None and self.min_coefficient is not None
        q = np.clip(self.coefficients(chunks), self.min_coefficient, self.max_coefficient)
        return [self.tokenizer.encode(row - self.min_coefficient) for row in q]

    def decode(self, tokens: Sequence[Sequence[int]], z: torch.Tensor | None = None) -> DecodedChunks:
        self._check_fitted()
        assert self.tokenizer is not None and self.min_coefficient is not None
        n = self.horizon * self.action_dim
        q = np.zeros((len(tokens), n), dtype=np.float64)
        malformed = np.zeros(len(tokens), dtype=bool)
        for i, sequence in enumerate(tokens):
            ok = all(0 <= int(t) < len(self.tokenizer) for t in sequence)
            symbols = [
                c
                for t in sequence
                if 0 <= int(t) < len(self.tokenizer)
                for c in self.tokenizer.token_codes(int(t))
            ]
            malformed[i] = not ok or len(symbols) != n
            kept = np.asarray(symbols[:n], dtype=np.float64) + self.min_coefficient
            q[i, : len(kept)] = kept  # missing high frequencies stay 0
        coeff = q.reshape(len(tokens), self.horizon, self.action_dim) / self.scale
        actions = idct(coeff, type=2, axis=1, norm="ortho")
        return DecodedChunks(torch.as_tensor(actions, dtype=torch.float32), torch.as_tensor(malformed))

    def state(self) -> dict[str, Any]:
        return {
            **super().state(),
            "scale": self.scale,
            "vocab_size": self._vocab_size,
            "min_frequency": self.min_frequency,
            "min_coefficient": self.min_coefficient,
            "max_coefficient": self.max_coefficient,
            "vocabulary": self.tokenizer.to_dict() if self.tokenizer is not None else None,
        }
