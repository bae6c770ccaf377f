"""Residual VQ over action chunks, after VQ-BeT (Lee et al., "Behavior Generation with Latent
Actions", ICML 2024).

An MLP encodes the flattened H-step chunk; ``levels`` vector quantizers code it residually (the
first its encoding, the next what the first left over), and an MLP decodes the summed code
vectors. VQ-BeT's offset head, an MLP on z_t and the code vectors, adds a continuous correction
to the decoded chunk, so the tokens choose a coarse motion and the state refines it. A chunk is
``levels`` tokens: level l's code c is token ``l * codes_per_level + c``, so position and id agree.

Where ours differs from VQ-BeT: its offset head is trained with the behaviour policy on the task
data only; ours is fitted on the pretraining chunks with the rest, and few-shot training then fine-
tunes it on the task's demos (`ChunkTokenPolicy`'s ``finetune_representation``). A sequence with a
token of the wrong level, or of other than ``levels`` tokens, is repaired (the level's code taken
modulo, missing levels left out of the sum) and counted as malformed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from prise.actions.chunk_representation import DecodedChunks
from prise.actions.learned_chunk_representation import LearnedChunkRepresentation
from prise.actions.prise.quantizer import VectorQuantizer
from prise.nn.mlp import MLP


class RvqRepresentation(LearnedChunkRepresentation):
    """Residual VQ codes of H-step chunks with an offset on z_t; see the module docstring.

    Args:
        action_dim: ``A``.
        horizon: ``H``, steps per chunk.
        latent_dim: width of z_t (the stage-I encoder's).
        levels: residual quantizers (VQ-BeT: 2, a primary and a secondary code).
        codes_per_level: codes of each quantizer (VQ-BeT: 16).
        code_dim: width of a code vector.
        width: hidden width of the encoder, decoder and offset head.
        fit_steps: the most training steps of `fit` (12,000: about 20 minutes on 2 CPU cores); it
            stops earlier, at the lowest L1 on validation chunks of the pretraining demos.
        fit_lr: Adam learning rate of `fit`.
        fitted: the weights are trained (set by `fit`; a checkpoint's state dict holds them).
        fit_val_every: training steps between validation measurements.
        fit_patience: measurements without a new lowest validation L1 after which `fit` stops.
        fit_record: what `fit` measured (set by `fit`; results.json's ``representation``).
    """

    name = "rvq"

    def __init__(
        self,
        action_dim: int,
        horizon: int = 10,
        latent_dim: int = 64,
        levels: int = 2,
        codes_per_level: int = 16,
        code_dim: int = 32,
        width: int = 128,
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
        if levels < 1 or codes_per_level < 2:
            raise ValueError(f"need levels >= 1 and codes_per_level >= 2, got {levels} and {codes_per_level}")
        self.latent_dim, self.levels, self.codes_per_level = (
            int(latent_dim),
            int(levels),
            int(codes_per_level),
        )
        self.code_dim, self.width = int(code_dim), int(width)
        flat = horizon * action_dim
        self.encoder = MLP(flat, code_dim, width, 3)
        self.quantizers = nn.ModuleList(VectorQuantizer(codes_per_level, code_dim) for _ in range(levels))
        self.decoder = MLP(code_dim, flat, width, 3)
        self.offset = MLP(latent_dim + levels * code_dim, flat, width, 3)

    @property
    def vocab_size(self) -> int:
        return self.levels * self.codes_per_level

    @property
    def max_tokens(self) -> int:
        return self.levels

    def quantize(self, chunks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-level code vectors ``(N, levels, d)`` (straight-through), codes ``(N, levels)`` and
        the VQ loss of residually coding the chunks' encodings."""
        residual = self.encoder(chunks.flatten(1))
        vectors, codes, loss = [], [], residual.new_zeros(())
        for quantizer in self.quantizers:
            e, c, loss_vq = quantizer(residual)
            vectors.append(e)
            codes.append(c)
            loss = loss + loss_vq
            residual = residual - e.detach()
        return torch.stack(vectors, 1), torch.stack(codes, 1), loss

    def _actions(self, vectors: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        coarse = self.decoder(vectors.sum(1)).view(-1, self.horizon, self.action_dim)
        offset = self.offset(torch.cat([z, vectors.flatten(1)], -1)).view(-1, self.horizon, self.action_dim)
        return coarse, coarse + offset

    def fit_loss(self, chunks: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        vectors, codes, loss_vq = self.quantize(chunks)
        coarse, _ = self._actions(vectors, z)
        _, refined = self._actions(vectors.detach(), z)
        # the residual VQ-VAE's L1 reconstruction and VQ terms, then the offset head's L1 on top
        return (coarse - chunks).abs().mean() + loss_vq + (refined - chunks).abs().mean(), codes

    @torch.no_grad()
    def after_fit_step(self, chunks: torch.Tensor, codes: torch.Tensor, generator: torch.Generator) -> None:
        for level, quantizer in enumerate(self.quantizers):  # codes that fall out of use restart
            dead = quantizer.record_usage(quantizer.code_counts(codes[:, level]))
            if len(dead):
                queries = self.encoder(chunks.flatten(1))
                pick = torch.randint(len(queries), (len(dead),), generator=generator)
                quantizer.restart_codes(dead, queries[pick])

    def chunk_tokens(self, chunks: torch.Tensor) -> torch.Tensor:
        codes = self.quantize(chunks)[1]  # level l's codes are tokens l * codes_per_level + code
        return codes + torch.arange(self.levels, device=codes.device) * self.codes_per_level

    @torch.no_grad()
    def encode(self, chunks: np.ndarray) -> list[list[int]]:
        self._check_fitted()
        return self.chunk_tokens(torch.as_tensor(self._check_chunks(chunks), dtype=torch.float32)).tolist()

    @torch.no_grad()
    def decode(self, tokens: Sequence[Sequence[int]], z: torch.Tensor | None = None) -> DecodedChunks:
        self._check_fitted()
        z = self.require_latents(z)
        vectors = torch.zeros(len(tokens), self.levels, self.code_dim)
        malformed = torch.zeros(len(tokens), dtype=torch.bool)
        for i, sequence in enumerate(tokens):
            ids = [int(t) for t in sequence]
            malformed[i] = len(ids) != self.levels or any(
                t // self.codes_per_level != level for level, t in enumerate(ids)
            )
            for level, t in enumerate(ids[: self.levels]):
                code = torch.tensor(t % self.codes_per_level)
                vectors[i, level] = self.quantizers[level].embed(code)
        _, actions = self._actions(vectors.to(z.device), z.float())
        return DecodedChunks(actions.float(), malformed)

    def decode_tokens(self, tokens: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        codes = tokens - torch.arange(self.levels, device=tokens.device) * self.codes_per_level
        vectors = torch.stack([q.embed(codes[:, level]) for level, q in enumerate(self.quantizers)], 1)
        return self._actions(vectors, z)[1]

    def finetuned_parameters(self) -> list[nn.Parameter]:
        """The offset head: VQ-BeT trains it with the behaviour policy on the task's data, the
        residual VQ-VAE frozen."""
        return list(self.offset.parameters())

    def state(self) -> dict[str, Any]:
        return {
            **super().state(),
            "levels": self.levels,
            "codes_per_level": self.codes_per_level,
            "code_dim": self.code_dim,
            "width": self.width,
        }
