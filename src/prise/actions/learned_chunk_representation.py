"""A chunk representation with weights of its own, decoded on the state z_t (FSQ, residual VQ):
trained on the pretraining chunks and their first steps' latents by `fit`, then frozen.

How long to train it is a budget no paper fixes for this CPU scale, so it is chosen on pretraining
validation data, never on held-out tasks (the project's rule, docs/results.md): given validation
chunks (the policy holds out every 10th pretraining demo), `fit` measures their reconstruction L1
every ``fit_val_every`` steps, stops after ``fit_patience`` measurements without a new lowest or at
``fit_steps`` (the cap), and keeps the weights of the lowest. ``fit_record`` says what it saw."""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

import numpy as np
import torch
from torch import nn

from prise.actions.chunk_representation import ChunkRepresentation

FIT_BATCH = 256
FIT_VALIDATION_CHUNKS = 4096  # an evenly spaced subset of the validation chunks: a measurement costs ~0


class LearnedChunkRepresentation(ChunkRepresentation):
    """Base class of the learned chunk representations.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
        latent_dim: width of z_t (the stage-I encoder's).
        fit_steps: training steps of `fit` (batches of 256 chunks); with validation chunks, the cap.
        fit_lr: Adam learning rate of `fit`.
        fitted: the weights are trained (set by `fit`; a checkpoint's state dict holds them).
        fit_val_every: training steps between measurements of the validation chunks' L1.
        fit_patience: measurements without a new lowest L1 after which `fit` stops.
        fit_record: what `fit` measured (the curve, the step kept; set by `fit`).
    """

    conditioned = True

    def __init__(
        self,
        action_dim: int,
        horizon: int,
        latent_dim: int,
        fit_steps: int,
        fit_lr: float,
        fitted: bool,
        fit_val_every: int = 500,
        fit_patience: int = 4,
        fit_record: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(action_dim, horizon)
        if fit_steps < 1 or fit_val_every < 1 or fit_patience < 1:
            raise ValueError(
                f"fit_steps, fit_val_every and fit_patience must be >= 1, got {fit_steps}, "
                f"{fit_val_every} and {fit_patience}"
            )
        self.latent_dim = int(latent_dim)
        self.fit_steps, self.fit_lr, self._fitted = int(fit_steps), float(fit_lr), bool(fitted)
        self.fit_val_every, self.fit_patience = int(fit_val_every), int(fit_patience)
        self.fit_record: dict[str, Any] | None = fit_record

    @property
    def fitted(self) -> bool:
        return self._fitted

    @abstractmethod
    def fit_loss(self, chunks: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The training loss of a batch of chunks ``(B, H, A)`` and latents ``(B, D)``, and the
        batch's codes (for `after_fit_step`)."""

    @abstractmethod
    def chunk_tokens(self, chunks: torch.Tensor) -> torch.Tensor:
        """The token ids ``(N, max_tokens)`` the encoder gives chunks ``(N, H, A)`` (`encode`'s)."""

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

    def fit(
        self,
        chunks: np.ndarray,
        z: torch.Tensor | None = None,
        validation: tuple[np.ndarray, torch.Tensor] | None = None,
    ) -> None:
        """Train on ``chunks`` and their latents ``z``; with ``validation`` (other demos' chunks
        and latents), keep the weights of the lowest validation L1 (see the module docstring)."""
        target = torch.as_tensor(self._check_chunks(chunks), dtype=torch.float32)
        z = torch.as_tensor(self.require_latents(z), dtype=torch.float32)
        if len(z) != len(target):
            raise ValueError(f"{len(target)} chunks but {len(z)} latents")
        val = self._validation_set(validation)
        optim = torch.optim.Adam([p for p in self.parameters() if p.requires_grad], lr=self.fit_lr)
        generator = torch.Generator().manual_seed(0)  # the batches; the weights follow the run's seed
        curve: list[list[float]] = []
        best_l1, best_step, best_weights = math.inf, 0, None
        self.train()
        for step in range(1, self.fit_steps + 1):
            rows = torch.randint(len(target), (min(FIT_BATCH, len(target)),), generator=generator)
            loss, codes = self.fit_loss(target[rows], z[rows])
            optim.zero_grad()
            loss.backward()
            optim.step()
            self.after_fit_step(target[rows], codes, generator)
            if val is None or (step % self.fit_val_every and step != self.fit_steps):
                continue
            l1 = self.reconstruction_l1(*val)
            curve.append([step, l1])
            if l1 < best_l1:
                best_l1, best_step = l1, step
                best_weights = {k: v.detach().clone() for k, v in self.state_dict().items()}
            elif step - best_step >= self.fit_patience * self.fit_val_every:
                break
        if best_weights is not None:
            self.load_state_dict(best_weights)
        self.eval()
        self._fitted = True
        if val is not None:
            self.fit_record = {
                "rule": f"lowest validation L1 every {self.fit_val_every} steps, stopped after "
                f"{self.fit_patience} without a new lowest, at most {self.fit_steps} steps",
                "validation_chunks": len(val[0]),
                "steps_trained": int(curve[-1][0]),
                "step_kept": best_step,
                "validation_l1": best_l1,
                "curve": curve,
            }

    def _validation_set(
        self, validation: tuple[np.ndarray, torch.Tensor] | None
    ) -> tuple[torch.Tensor, torch.Tensor] | None:
        if validation is None:
            return None
        chunks = torch.as_tensor(self._check_chunks(validation[0]), dtype=torch.float32)
        z = torch.as_tensor(self.require_latents(validation[1]), dtype=torch.float32)
        if len(chunks) != len(z) or not len(chunks):
            raise ValueError(f"validation: {len(chunks)} chunks and {len(z)} latents (need as many, > 0)")
        keep = torch.linspace(0, len(chunks) - 1, min(len(chunks), FIT_VALIDATION_CHUNKS)).long()
        return chunks[keep], z[keep]

    @torch.no_grad()
    def reconstruction_l1(self, chunks: torch.Tensor, z: torch.Tensor) -> float:
        """The L1 per action dimension of chunks decoded from their own tokens (in eval mode)."""
        was_training = self.training
        self.eval()
        l1 = float((self.decode_tokens(self.chunk_tokens(chunks), z) - chunks).abs().mean())
        self.train(was_training)
        return l1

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
            "fit_val_every": self.fit_val_every,
            "fit_patience": self.fit_patience,
            "fit_record": self.fit_record,
        }
