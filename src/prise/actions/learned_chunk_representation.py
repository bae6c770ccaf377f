"""A chunk representation with weights of its own, decoded on the state z_t (FSQ, residual VQ):
trained on the pretraining chunks and their first steps' latents by `fit`, then frozen."""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np
import torch
from torch import nn

from prise.actions.chunk_representation import ChunkRepresentation

FIT_BATCH = 256


class LearnedChunkRepresentation(ChunkRepresentation):
    """Base class of the learned chunk representations.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
        latent_dim: width of z_t (the stage-I encoder's).
        fit_steps: training steps of `fit` (batches of 256 chunks).
        fit_lr: Adam learning rate of `fit`.
        fitted: the weights are trained (set by `fit`; a checkpoint's state dict holds them).
    """

    conditioned = True

    def __init__(
        self, action_dim: int, horizon: int, latent_dim: int, fit_steps: int, fit_lr: float, fitted: bool
    ) -> None:
        super().__init__(action_dim, horizon)
        self.latent_dim = int(latent_dim)
        self.fit_steps, self.fit_lr, self._fitted = int(fit_steps), float(fit_lr), bool(fitted)

    @property
    def fitted(self) -> bool:
        return self._fitted

    @abstractmethod
    def fit_loss(self, chunks: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The training loss of a batch of chunks ``(B, H, A)`` and latents ``(B, D)``, and the
        batch's codes (for `after_fit_step`)."""

    @abstractmethod
    def decode_tokens(self, tokens: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The chunks ``(N, H, A)`` of well-formed token sequences ``(N, max_tokens)`` on latents
        ``z``, with gradients (few-shot fine-tuning trains through it; `decode` repairs and counts
        malformed sequences and is what rollouts call)."""

    @abstractmethod
    def finetuned_parameters(self) -> list[nn.Parameter]:
        """The weights few-shot training fine-tunes on the task's demos (the rest stays as fitted
        on the pretraining demos): the part of the decoder its paper adapts to a new task."""

    def after_fit_step(self, chunks: torch.Tensor, codes: torch.Tensor, generator: torch.Generator) -> None:
        """Called after each optimizer step of `fit` (residual VQ restarts codes fallen out of use)."""

    def fit(self, chunks: np.ndarray, z: torch.Tensor | None = None) -> None:
        target = torch.as_tensor(self._check_chunks(chunks), dtype=torch.float32)
        z = torch.as_tensor(self.require_latents(z), dtype=torch.float32)
        if len(z) != len(target):
            raise ValueError(f"{len(target)} chunks but {len(z)} latents")
        optim = torch.optim.Adam([p for p in self.parameters() if p.requires_grad], lr=self.fit_lr)
        generator = torch.Generator().manual_seed(0)  # the batches; the weights follow the run's seed
        self.train()
        for _ in range(self.fit_steps):
            rows = torch.randint(len(target), (min(FIT_BATCH, len(target)),), generator=generator)
            loss, codes = self.fit_loss(target[rows], z[rows])
            optim.zero_grad()
            loss.backward()
            optim.step()
            self.after_fit_step(target[rows], codes, generator)
        self.eval()
        self._fitted = True

    def require_latents(self, z: torch.Tensor | None) -> torch.Tensor:
        """``z``, or an error saying this representation is decoded on the state."""
        if z is None:
            raise ValueError(f"{self.name} is decoded on the state: give the latents z of the chunks")
        return z

    def state(self) -> dict[str, Any]:
        return {
            **super().state(),
            "latent_dim": self.latent_dim,
            "fit_steps": self.fit_steps,
            "fit_lr": self.fit_lr,
            "fitted": self._fitted,
        }
