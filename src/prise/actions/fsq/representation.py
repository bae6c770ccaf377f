"""FSQ chunk codes, after QueST (Mete et al., "QueST: Self-Supervised Skill Abstractions for
Learning Continuous Control", NeurIPS 2024).

An H-step chunk goes through a causal 1-D convolution and a causally masked transformer; the
outputs at the ends of ``num_tokens`` equal segments are projected to ``len(levels)`` dimensions
and finite-scalar quantized (`FiniteScalarQuantizer`): a chunk is ``num_tokens`` tokens of a
``prod(levels)`` vocabulary. The decoder reads the codes *and the state z_t* of the chunk's first
step, so a code means "this motion, here". Encoder, quantizer and decoder are trained together on
the pretraining chunks by the L1 of the reconstruction (``fit``), then frozen (the decoder but for
few-shot fine-tuning, below).

Where ours differs from QueST: its decoder is a transformer over the codes (its released code
decodes from the codes alone, `SkillVAE.decode_actions`; observation tokens are an option); ours is
an MLP on ``[z_t, codes]`` (the same z_t every representation here gets). As in QueST's few-shot
stage, the decoder is fine-tuned on the task's demos (its ``l1_loss_scale``; `ChunkTokenPolicy`'s
``finetune_representation``), the encoder kept frozen. A sequence of other than ``num_tokens``
tokens is repaired (extra dropped, missing ones the middle code, all zeros) and counted as
malformed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from prise.actions.chunk_representation import DecodedChunks
from prise.actions.fsq.quantizer import FiniteScalarQuantizer
from prise.actions.learned_chunk_representation import LearnedChunkRepresentation
from prise.nn.mlp import MLP


class CausalChunkEncoder(nn.Module):
    """Conv1d over time (left-padded: step t sees steps <= t), then a causal transformer; the
    outputs at each segment's last step are the chunk's ``num_tokens`` latents."""

    def __init__(self, action_dim: int, horizon: int, num_tokens: int, width: int, out_dim: int) -> None:
        super().__init__()
        self.horizon, self.num_tokens = horizon, num_tokens
        self.conv = nn.Conv1d(action_dim, width, kernel_size=3)
        layer = nn.TransformerEncoderLayer(width, 2, 2 * width, 0.0, activation="gelu", batch_first=True)
        self.blocks = nn.TransformerEncoder(layer, 2, enable_nested_tensor=False)
        self.position = nn.Parameter(torch.zeros(horizon, width))
        self.out = nn.Linear(width, out_dim)

    def forward(self, chunks: torch.Tensor) -> torch.Tensor:
        x = nn.functional.pad(chunks.transpose(1, 2), (2, 0))  # (N, A, 2 + H): causal
        x = nn.functional.gelu(self.conv(x)).transpose(1, 2) + self.position  # (N, H, W)
        mask = nn.Transformer.generate_square_subsequent_mask(self.horizon, device=x.device, dtype=x.dtype)
        x = self.blocks(x, mask=mask, is_causal=True)
        ends = torch.arange(1, self.num_tokens + 1, device=x.device) * (self.horizon // self.num_tokens) - 1
        return self.out(x[:, ends])  # (N, n, d)


class FsqRepresentation(LearnedChunkRepresentation):
    """FSQ codes of H-step chunks, decoded on z_t; see the module docstring.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk (a multiple of ``num_tokens``).
        latent_dim: width of z_t (the stage-I encoder's).
        levels: FSQ levels per code dimension (QueST: 8, 5, 5, 5; 1,000 codes).
        num_tokens: codes per chunk (QueST downsamples its chunk by 4 or 8).
        width: the encoder's and decoder's width.
        fit_steps: the most training steps of `fit` (12,000: about 20 minutes on 2 CPU cores); it
            stops earlier, at the lowest L1 on validation chunks of the pretraining demos.
        fit_lr: Adam learning rate of `fit`.
        fitted: the weights are trained (set by `fit`; a checkpoint's state dict holds them).
        fit_val_every: training steps between validation measurements.
        fit_patience: measurements without a new lowest validation L1 after which `fit` stops.
        fit_record: what `fit` measured (set by `fit`; results.json's ``representation``).
    """

    name = "fsq"

    def __init__(
        self,
        action_dim: int,
        horizon: int = 10,
        latent_dim: int = 64,
        levels: Sequence[int] = (8, 5, 5, 5),
        num_tokens: int = 2,
        width: int = 64,
        fit_steps: int = 12000,
        fit_lr: float = 1e-3,
        fitted: bool = False,
        fit_val_every: int = 500,
        fit_patience: int = 4,
        fit_record: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(
            action_dim,
            horizon,
            latent_dim,
            fit_steps,
            fit_lr,
            fitted,
            fit_val_every,
            fit_patience,
            fit_record,
        )
        if num_tokens < 1 or horizon % num_tokens:
            raise ValueError(f"horizon {horizon} must be a multiple of num_tokens {num_tokens}")
        self.num_tokens, self.width = int(num_tokens), int(width)
        self.quantizer = FiniteScalarQuantizer(levels)
        self.encoder = CausalChunkEncoder(action_dim, horizon, num_tokens, width, self.quantizer.dim)
        self.decoder = MLP(latent_dim + num_tokens * self.quantizer.dim, horizon * action_dim, 4 * width, 3)

    @property
    def vocab_size(self) -> int:
        return self.quantizer.num_codes

    @property
    def max_tokens(self) -> int:
        return self.num_tokens

    def reconstruct(self, chunks: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The decoded chunks ``(N, H, A)`` of chunks through the codes, and the codes ``(N, n)``."""
        values, index = self.quantizer(self.encoder(chunks))
        flat = torch.cat([z, values.flatten(1)], dim=-1)
        return self.decoder(flat).view(-1, self.horizon, self.action_dim), index

    def fit_loss(self, chunks: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        decoded, codes = self.reconstruct(chunks, z)
        return (decoded - chunks).abs().mean(), codes  # L1 reconstruction, as QueST's

    def chunk_tokens(self, chunks: torch.Tensor) -> torch.Tensor:
        return self.quantizer(self.encoder(chunks))[1]

    @torch.no_grad()
    def encode(self, chunks: np.ndarray) -> list[list[int]]:
        self._check_fitted()
        return self.chunk_tokens(torch.as_tensor(self._check_chunks(chunks), dtype=torch.float32)).tolist()

    @torch.no_grad()
    def decode(self, tokens: Sequence[Sequence[int]], z: torch.Tensor | None = None) -> DecodedChunks:
        self._check_fitted()
        z = self.require_latents(z)
        middle = int(self.quantizer.index(torch.zeros(self.quantizer.dim)))
        index = torch.full((len(tokens), self.num_tokens), middle, dtype=torch.long)
        malformed = torch.zeros(len(tokens), dtype=torch.bool)
        for i, sequence in enumerate(tokens):
            valid = [int(t) for t in sequence if 0 <= int(t) < self.vocab_size]
            malformed[i] = len(valid) != len(sequence) or len(valid) != self.num_tokens
            kept = valid[: self.num_tokens]
            index[i, : len(kept)] = torch.as_tensor(kept, dtype=torch.long)
        return DecodedChunks(self.decode_tokens(index.to(z.device), z.float()).float(), malformed)

    def decode_tokens(self, tokens: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        values = self.quantizer.values(tokens)
        return self.decoder(torch.cat([z, values.flatten(1)], dim=-1)).view(-1, self.horizon, self.action_dim)

    def finetuned_parameters(self) -> list[nn.Parameter]:
        """The decoder: QueST's few-shot stage fine-tunes it (``l1_loss_scale``), the encoder frozen."""
        return list(self.decoder.parameters())

    def state(self) -> dict[str, Any]:
        return {
            **super().state(),
            "levels": [int(n) for n in self.quantizer.levels],
            "num_tokens": self.num_tokens,
            "width": self.width,
        }
