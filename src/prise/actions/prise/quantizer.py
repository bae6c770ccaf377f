"""PRISE's vector quantizer F: action queries to the nearest of C codes (van den Oord et al., 2017)."""

from __future__ import annotations

import torch
from torch import nn


class VectorQuantizer(nn.Module):
    """Nearest-code quantization with a straight-through gradient, usage tracking and optional
    dead-code restart.

    Args:
        num_codes: ``C`` (paper: 10).
        code_dim: width of a code.
        beta: commitment weight in ``||sg(q) - e||^2 + beta * ||q - sg(e)||^2``.
        restart_dead_codes: re-seed codes that fell out of use with recent queries.
        dead_threshold: a code is dead when its share of recent assignments (EMA) is below this.
        usage_decay: EMA decay of the per-code usage share.
    """

    def __init__(
        self,
        num_codes: int = 10,
        code_dim: int = 64,
        beta: float = 0.25,
        restart_dead_codes: bool = True,
        dead_threshold: float = 1e-3,
        usage_decay: float = 0.99,
    ) -> None:
        super().__init__()
        self.codebook = nn.Embedding(num_codes, code_dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / num_codes, 1.0 / num_codes)
        self.num_codes, self.beta = num_codes, beta
        self.restart, self.dead_threshold, self.usage_decay = restart_dead_codes, dead_threshold, usage_decay
        self.register_buffer("usage", torch.full((num_codes,), 1.0 / num_codes))
        self.register_buffer("counts", torch.zeros(num_codes))  # assignments since reset_counts()

    def codes_of(self, q: torch.Tensor) -> torch.Tensor:
        """Index of the nearest code for each query ``(..., D)`` -> ``(...)`` (distances in fp32)."""
        flat = q.reshape(-1, q.shape[-1]).float()
        w = self.codebook.weight.float()
        dist2 = flat.pow(2).sum(1, keepdim=True) - 2 * flat @ w.t() + w.pow(2).sum(1)[None]
        return dist2.argmin(dim=1).reshape(q.shape[:-1])

    def embed(self, codes: torch.Tensor) -> torch.Tensor:
        """The code vectors ``e_k`` of ``codes``."""
        return self.codebook(codes)

    def forward(
        self, q: torch.Tensor, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Quantize queries ``q`` ``(..., D)``; ``mask`` ``(...)`` marks real steps.

        Returns ``(e_st, codes, loss_vq)``: the straight-through code vectors (forward value ``e``,
        gradient to ``q``), the code indices, and the VQ loss averaged over unmasked steps. Usage
        tracking and dead-code restarts are separate calls (`record_usage`, `restart_codes`), so
        that the caller can first sum counts across processes.
        """
        codes = self.codes_of(q)
        e = self.embed(codes).to(q.dtype)
        # loss_vq = ||sg(q) - e||^2 + beta * ||q - sg(e)||^2  (VQ-VAE codebook + commitment terms)
        per_step = (q.detach() - e).pow(2).mean(-1) + self.beta * (q - e.detach()).pow(2).mean(-1)
        if mask is None:
            mask = torch.ones_like(per_step, dtype=torch.bool)
        loss_vq = (per_step * mask).sum() / mask.sum().clamp(min=1)
        e_st = q + (e - q).detach()  # straight-through estimator
        return e_st, codes, loss_vq

    def code_counts(self, codes: torch.Tensor) -> torch.Tensor:
        """How often each of the C codes occurs in ``codes`` (float, for summing across processes)."""
        return torch.bincount(codes.flatten(), minlength=self.num_codes).float()

    @torch.no_grad()
    def record_usage(self, counts: torch.Tensor) -> torch.Tensor:
        """Add a step's assignment ``counts`` (summed over every process) to the usage EMA and to
        `counts`; returns the indices of codes that are now dead (below ``dead_threshold``)."""
        self.counts += counts
        share = counts / counts.sum().clamp(min=1)
        self.usage.mul_(self.usage_decay).add_((1 - self.usage_decay) * share)
        if not self.restart:
            return self.usage.new_zeros(0, dtype=torch.long)
        return (self.usage < self.dead_threshold).nonzero().flatten()

    @torch.no_grad()
    def restart_codes(self, dead: torch.Tensor, vectors: torch.Tensor) -> None:
        """Re-seed codes ``dead`` with ``vectors`` (recent queries; the same on every process)."""
        self.codebook.weight[dead] = vectors.to(self.codebook.weight.dtype)
        self.usage[dead] = 1.0 / self.num_codes

    def reset_counts(self) -> torch.Tensor:
        """Return the assignment counts gathered since the last call, and zero them."""
        out = self.counts.clone()
        self.counts.zero_()
        return out


def perplexity(counts: torch.Tensor) -> torch.Tensor:
    """``exp(H)`` of the code distribution given by assignment ``counts`` (C when all codes are
    used evenly, 1 when one code takes every step)."""
    p = counts.float() / counts.sum().clamp(min=1)
    return torch.exp(-(p * torch.log(p.clamp(min=1e-12))).sum())


def codes_used(counts: torch.Tensor, min_share: float = 0.01) -> int:
    """How many codes take at least ``min_share`` of the assignments (the one "codes used" metric
    of stage I, stage II and the plots)."""
    return int((counts.float() / counts.sum().clamp(min=1) >= min_share).sum())
