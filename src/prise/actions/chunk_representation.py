"""The second kind of action representation: an H-step action chunk <-> a sequence of tokens.

PRISE's representation (`prise.actions.representation.ActionRepresentation`) codes each *step*
and lets one token stand for a variable number of steps. The representations this module's
subclasses implement code a fixed-length *chunk* of H actions into several tokens, which a policy
then predicts one after another (an autoregressive token decoder) and plays open loop:

- FAST (Pertsch et al., 2025): DCT of the chunk, scaled and rounded, then BPE (`actions/fast`);
- per-dimension bins (RT-2, OpenVLA): one token per action dimension per step (`actions/bins`);
- FSQ chunk codes (QueST, Mete et al., 2024): a causal encoder of the chunk into a few finite
  scalar-quantized codes, decoded on the state z_t (`actions/fsq`);
- residual VQ chunk codes with an offset head on z_t (VQ-BeT, Lee et al., 2024; `actions/rvq`).

A chunk representation is fitted on the pretraining demos' actions (``fit``), encodes a batch of
chunks into token sequences (``encode``), and decodes token sequences back to chunks
(``decode``). A policy's sequence need not be one the encoder could emit: ``decode`` always
returns whole chunks and says which sequences were *malformed* (how each representation repairs
them is in its docstring), so a rollout never fails on a bad sequence and the rate is counted.

Its weights (if any) are its ``state_dict``; ``state()`` holds the rest in plain types, given back
to the constructor as keyword arguments, so a checkpoint rebuilds it without refitting.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn


@dataclass(frozen=True)
class DecodedChunks:
    """What `ChunkRepresentation.decode` gives back.

    Attributes:
        actions: ``(N, H, A)`` float32 chunks.
        malformed: ``(N,)`` bool, the sequences that did not decode to exactly one chunk as the
            encoder would have written it (repaired; see the representation).
    """

    actions: torch.Tensor
    malformed: torch.Tensor


class ChunkRepresentation(nn.Module, ABC):
    """Base class of the chunk representations (see the module docstring).

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
    """

    name: ClassVar[str]  # registry name
    # decoded on the state: `fit` and `decode` take the latents z_t of the chunks' first steps
    conditioned: ClassVar[bool] = False

    def __init__(self, action_dim: int, horizon: int) -> None:
        super().__init__()
        if action_dim < 1 or horizon < 1:
            raise ValueError(f"action_dim and horizon must be >= 1, got {action_dim} and {horizon}")
        self.action_dim, self.horizon = int(action_dim), int(horizon)

    @property
    @abstractmethod
    def vocab_size(self) -> int:
        """Token ids are in ``[0, vocab_size)``."""

    @property
    @abstractmethod
    def max_tokens(self) -> int:
        """The longest sequence a chunk can take (the autoregressive decoder's cap)."""

    @property
    @abstractmethod
    def fitted(self) -> bool:
        """Whether `fit` has run (or the state of a fitted one was given)."""

    @abstractmethod
    def fit(self, chunks: np.ndarray, z: torch.Tensor | None = None) -> None:
        """Fit on pretraining chunks ``(N, H, A)`` (and, for a `conditioned` one, the latents
        ``(N, D)`` of their first steps)."""

    @abstractmethod
    def encode(self, chunks: np.ndarray) -> list[list[int]]:
        """One token sequence per chunk of ``(N, H, A)``."""

    @abstractmethod
    def decode(self, tokens: Sequence[Sequence[int]], z: torch.Tensor | None = None) -> DecodedChunks:
        """Chunks of token sequences (``z``: the latents, for representations decoded on the state)."""

    def state(self) -> dict[str, Any]:
        """Constructor keyword arguments that rebuild the fitted representation (plain types)."""
        return {"action_dim": self.action_dim, "horizon": self.horizon}

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise RuntimeError(f"the {self.name} representation is not fitted: call fit(chunks) first")

    def _check_chunks(self, chunks: np.ndarray) -> np.ndarray:
        arr = np.asarray(chunks, dtype=np.float64)
        if arr.ndim != 3 or arr.shape[1:] != (self.horizon, self.action_dim):
            raise ValueError(f"chunks must be (N, {self.horizon}, {self.action_dim}); got {arr.shape}")
        return arr
