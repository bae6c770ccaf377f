"""An autoregressive decoder of a chunk's token sequence, conditioned on the latent state z_t.

A decoder-only transformer reads ``[z_t, x_1, ..., x_L]`` under a causal mask: the output at
``z_t`` predicts ``x_1``, the output at ``x_i`` predicts ``x_{i+1}``, and the output at ``x_L``
predicts end-of-sequence (id ``vocab_size``). Teacher-forced training is one pass over the whole
sequence; generation appends the argmax (or a sample) until every row has ended or reached the
length cap. The policies of the chunk representations (FAST, bins) predict with it, the way
pi0-FAST and OpenVLA predict action tokens after their prompt.
"""

from __future__ import annotations

import torch
from torch import nn


class TokenSequenceDecoder(nn.Module):
    """``p(x_1..x_L, EOS | z_t)`` over a vocabulary of ``vocab_size`` tokens.

    Args:
        latent_dim: width of ``z_t``.
        vocab_size: token ids ``[0, vocab_size)``; ``vocab_size`` is end-of-sequence.
        max_tokens: the longest sequence (positions are learned up to it).
        width: the transformer's width.
        depth: its layers.
        heads: its attention heads.
        dropout: its dropout.
    """

    def __init__(
        self,
        latent_dim: int,
        vocab_size: int,
        max_tokens: int,
        width: int = 128,
        depth: int = 2,
        heads: int = 4,
        dropout: float = 0.0,
    ) -> None:
        super().__init__()
        self.vocab_size, self.max_tokens = int(vocab_size), int(max_tokens)
        self.eos = self.vocab_size
        self.prefix = nn.Linear(latent_dim, width)
        self.embed = nn.Embedding(self.vocab_size, width)
        self.position = nn.Parameter(torch.zeros(self.max_tokens + 1, width))
        nn.init.normal_(self.position, std=0.02)
        layer = nn.TransformerEncoderLayer(
            width, heads, 4 * width, dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.blocks = nn.TransformerEncoder(layer, depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)
        self.out = nn.Linear(width, self.vocab_size + 1)

    def forward(self, z: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, L + 1, vocab_size + 1)`` of the next token after ``z`` and each of
        ``tokens`` ``(N, L)`` (ids past a row's end may be anything: they are masked out by
        causality for the positions before them)."""
        n, length = tokens.shape
        if length > self.max_tokens:
            raise ValueError(f"{length} tokens; the decoder holds at most {self.max_tokens}")
        x = torch.cat([self.prefix(z)[:, None], self.embed(tokens.clamp(0, self.vocab_size - 1))], dim=1)
        x = x + self.position[: length + 1]
        causal = nn.Transformer.generate_square_subsequent_mask(length + 1, device=z.device, dtype=x.dtype)
        return self.out(self.norm(self.blocks(x, mask=causal, is_causal=True)))

    def loss(self, z: torch.Tensor, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Teacher-forced cross-entropy of each row's ``lengths[i]`` tokens and its EOS, summed
        over the row's positions and averaged over rows (``tokens`` padded to ``(N, L)``)."""
        n, length = tokens.shape
        logits = self.forward(z, tokens)  # (N, L + 1, V + 1)
        target = torch.full((n, length + 1), -100, dtype=torch.long, device=tokens.device)
        pos = torch.arange(length + 1, device=tokens.device)[None]
        target[:, :length] = torch.where(pos[:, :length] < lengths[:, None], tokens, -100)
        target[torch.arange(n, device=tokens.device), lengths] = self.eos
        per = nn.functional.cross_entropy(
            logits.reshape(-1, logits.shape[-1]).float(),
            target.reshape(-1),
            reduction="none",
            ignore_index=-100,
        )
        return per.reshape(n, length + 1).sum(-1).mean()

    @torch.no_grad()
    def generate(
        self, z: torch.Tensor, sample: bool = False, max_tokens: int | None = None
    ) -> list[list[int]]:
        """Each row's token sequence, up to EOS or ``max_tokens`` (default: the decoder's cap):
        greedy, or sampled from the softmax with ``sample``."""
        cap = min(self.max_tokens, max_tokens or self.max_tokens)
        n = z.shape[0]
        tokens = torch.zeros(n, 0, dtype=torch.long, device=z.device)
        done = torch.zeros(n, dtype=torch.bool, device=z.device)
        lengths = torch.full((n,), cap, dtype=torch.long, device=z.device)
        for step in range(cap):
            logits = self.forward(z, tokens)[:, -1].float()
            nxt = torch.multinomial(torch.softmax(logits, -1), 1)[:, 0] if sample else logits.argmax(-1)
            ended = (nxt == self.eos) & ~done
            lengths[ended] = step
            done |= ended
            if bool(done.all()):
                break
            tokens = torch.cat([tokens, nxt.clamp(max=self.vocab_size - 1)[:, None]], dim=1)
        return [tokens[i, : int(lengths[i])].tolist() for i in range(n)]
