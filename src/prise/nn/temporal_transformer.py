"""The block-causal temporal transformer of PRISE's state encoder G (Zheng et al., 2024, Sec. 4.1)."""

from __future__ import annotations

import functools

import torch
import torch.nn.functional as F
from torch import nn


@functools.lru_cache(maxsize=64)
def block_causal_mask(steps: int, modalities: int, device: torch.device | None = None) -> torch.Tensor:
    """``(S*M, S*M)`` bool mask, True where attention is *blocked*: a token sees every modality of
    its own step and of earlier steps, nothing later. Cached: treat the result as read-only."""
    step_of = torch.arange(steps * modalities, device=device) // modalities
    return step_of[None, :] > step_of[:, None]


class TemporalTransformer(nn.Module):
    """Maps per-step modality tokens ``(N, T, M, D)`` to latent states ``(N, T, D)``.

    Tokens get a learned time position (per step) and modality embedding; attention is
    block-causal; a step's latent is the mean of its modality tokens at the output.
    ``z_t`` is the output at the last step.

    Args:
        embed_dim: token width ``D``.
        context: ``T``, the largest number of steps it will see.
        modalities: ``M``, tokens per step.
        depth: transformer layers (paper: 4).
        heads: attention heads (paper: 8).
        dropout: dropout inside the layers.
    """

    def __init__(
        self,
        embed_dim: int = 256,
        context: int = 10,
        modalities: int = 2,
        depth: int = 4,
        heads: int = 8,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        self.time_pos = nn.Parameter(torch.zeros(context, embed_dim))
        self.modality = nn.Parameter(torch.zeros(modalities, embed_dim))
        nn.init.normal_(self.time_pos, std=0.02)
        nn.init.normal_(self.modality, std=0.02)
        layer = nn.TransformerEncoderLayer(
            embed_dim, heads, 4 * embed_dim, dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.layers = nn.TransformerEncoder(layer, depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(embed_dim)
        self.context, self.modalities = context, modalities

    def _embed(self, tokens: torch.Tensor) -> torch.Tensor:
        n, steps, m, d = tokens.shape
        if steps > self.context or m != self.modalities:
            raise ValueError(
                f"expected at most {self.context} steps of {self.modalities} tokens, got {steps} x {m}"
            )
        x = tokens + self.time_pos[:steps, None] + self.modality[None]
        return x.reshape(n, steps * m, d)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        n, steps, m, d = tokens.shape
        x = self.layers(self._embed(tokens), mask=block_causal_mask(steps, m, tokens.device))
        return self.norm(x.reshape(n, steps, m, d).mean(dim=2))

    def latest(self, tokens: torch.Tensor) -> torch.Tensor:
        """``z_t`` for each sequence: the output at the last step, ``(N, D)``.

        Equal to ``forward(tokens)[:, -1]``, but the last layer computes only the last step's
        tokens (nothing later depends on the others), and the layers run as plain tensor ops
        (`nn.TransformerEncoderLayer`'s per-call checks cost as much as a small batch's compute):
        this is the rollout step.
        """
        n, steps, m, d = tokens.shape
        x = self._embed(tokens)
        *body, last = self.layers.layers
        allowed = ~block_causal_mask(steps, m, tokens.device)
        for layer in body:
            x = self._block(layer, x, allowed)
        return self.norm(self._block(last, x, None, queries=m).mean(dim=1))

    def _block(
        self,
        layer: nn.TransformerEncoderLayer,
        x: torch.Tensor,
        allowed: torch.Tensor | None,
        queries: int = 0,
    ) -> torch.Tensor:
        """``layer(x)`` (pre-norm) for the last ``queries`` tokens (0: all); ``allowed`` masks attention."""
        h = layer.norm1(x)
        y = x[:, -queries:] if queries else x
        y = y + layer.dropout1(self._attention(layer.self_attn, h, allowed, queries))
        # the layer's feed-forward block, from its public parts
        ff = layer.linear2(layer.dropout(layer.activation(layer.linear1(layer.norm2(y)))))
        return y + layer.dropout2(ff)

    def _attention(
        self, attn: nn.MultiheadAttention, h: torch.Tensor, allowed: torch.Tensor | None, queries: int
    ) -> torch.Tensor:
        """``attn(h[:, -queries:], h, h)``, projecting queries only for those tokens."""
        n, length, d = h.shape
        heads, w, b = attn.num_heads, attn.in_proj_weight, attn.in_proj_bias
        if queries:
            q = F.linear(h[:, -queries:], w[:d], b[:d]).view(n, queries, heads, d // heads).transpose(1, 2)
            k, v = F.linear(h, w[d:], b[d:]).view(n, length, 2, heads, d // heads).permute(2, 0, 3, 1, 4)
        else:
            q, k, v = F.linear(h, w, b).view(n, length, 3, heads, d // heads).permute(2, 0, 3, 1, 4)
        dropout = attn.dropout if self.training else 0.0
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed, dropout_p=dropout)
        return attn.out_proj(out.transpose(1, 2).reshape(n, out.shape[2], d))
