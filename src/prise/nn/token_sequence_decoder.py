"""An autoregressive decoder of a chunk's token sequence, conditioned on the latent state z_t.

A decoder-only transformer reads ``[z_t, x_1, ..., x_L]`` under a causal mask: the output at
``z_t`` predicts ``x_1``, the output at ``x_i`` predicts ``x_{i+1}``, and the output at ``x_L``
predicts end-of-sequence (id ``vocab_size``). Teacher-forced training is one pass over the whole
sequence; generation appends the argmax (or a sample) until every row has ended or reached the
length cap. The policies of the chunk representations (FAST, bins) predict with it, the way
pi0-FAST and OpenVLA predict action tokens after their prompt.

Sequences of one batch differ in length (FAST's chunks: 7 tokens on average, up to ~20), so a batch
padded to its longest is mostly padding. The loss therefore sorts the rows by length and runs them
in ``length_buckets`` groups, each padded to its own longest, and projects to the vocabulary only
the positions that have a target. The loss and its gradient are the same sums (to float rounding).
A FAST-shaped step (128x2, batch 128, lengths 1-20) took 187 ms in 4 groups against 242 ms in one
(`bench/token_decoder.py`, `results/bench/token-decoder-buckets-2026-12-18.json`); real FAST chunks
are shorter than that bench's (7 tokens on average), which leaves more padding to skip.

Generation keeps each layer's keys and values (a KV cache) and runs only the newest position per
token, where a full pass over the prefix would redo every earlier one: bins' 32-token plan for 40
envs took 1,009 ms by full passes, 32 passes over up to 33 positions (`bench/token_decoder.py
--generate`). The cached step is the same layer arithmetic (pre-norm, GELU, the layer's own
weights), so its logits equal the full pass's to float rounding (tested).
"""

from __future__ import annotations

import torch
from torch import nn

# Run a batch in length groups only where they leave at most this share of its padded positions:
# a group is a forward pass of its own, which costs more than it saves on short or equal lengths
# (FSQ's and RVQ's 2 codes, bins' H x A).
BUCKETS_WORTH = 0.8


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
        length_buckets: the teacher-forced loss runs a batch's rows, sorted by length, in this many
            groups, each padded to its own longest (1: the whole batch padded to its longest).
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
        length_buckets: int = 4,
    ) -> None:
        super().__init__()
        if length_buckets < 1:
            raise ValueError(f"length_buckets={length_buckets}: expected at least 1")
        self.vocab_size, self.max_tokens = int(vocab_size), int(max_tokens)
        self.length_buckets = int(length_buckets)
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
        return self.out(self.norm(self._hidden(z, tokens)))

    def _hidden(self, z: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """The transformer's outputs ``(N, L + 1, width)`` at ``z`` and each of ``tokens``."""
        n, length = tokens.shape
        if length > self.max_tokens:
            raise ValueError(f"{length} tokens; the decoder holds at most {self.max_tokens}")
        x = torch.cat([self.prefix(z)[:, None], self.embed(tokens.clamp(0, self.vocab_size - 1))], dim=1)
        x = x + self.position[: length + 1]
        causal = nn.Transformer.generate_square_subsequent_mask(length + 1, device=z.device, dtype=x.dtype)
        return self.blocks(x, mask=causal, is_causal=True)

    def loss(self, z: torch.Tensor, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Teacher-forced cross-entropy of each row's ``lengths[i]`` tokens and its EOS, summed
        over the row's positions and averaged over rows (``tokens`` padded to ``(N, L)``): the
        rows in `length_buckets` groups by length, each cut to its longest, where that saves
        enough padding (`BUCKETS_WORTH`; module docstring)."""
        n = tokens.shape[0]
        groups = [
            g for g in torch.tensor_split(torch.argsort(lengths, stable=True), self.length_buckets) if len(g)
        ]
        padded = sum(len(g) * (int(lengths[g].max()) + 1) for g in groups)
        if padded > BUCKETS_WORTH * n * (int(lengths.max()) + 1):  # equal lengths: one batch is cheaper
            return self._summed_loss(z, tokens, lengths) / n
        total = z.new_zeros((), dtype=torch.float32)
        for rows in groups:
            total = total + self._summed_loss(z[rows], tokens[rows], lengths[rows])
        return total / n

    def _summed_loss(self, z: torch.Tensor, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """The cross-entropy summed over the rows' ``lengths[i] + 1`` positions with a target,
        the rows cut to their longest."""
        length = int(lengths.max())
        tokens = tokens[:, :length]
        n = tokens.shape[0]
        hidden = self._hidden(z, tokens)  # (n, length + 1, width)
        target = torch.cat([tokens, tokens.new_zeros(n, 1)], dim=1)
        target[torch.arange(n, device=tokens.device), lengths] = self.eos
        has_target = torch.arange(length + 1, device=tokens.device)[None] <= lengths[:, None]
        if bool(has_target.all()):  # equal lengths: nothing to leave out, no copy
            hidden, target = hidden.reshape(-1, hidden.shape[-1]), target.reshape(-1)
        else:  # only where there is something to predict
            hidden, target = hidden[has_target], target[has_target]
        logits = self.out(self.norm(hidden))
        return nn.functional.cross_entropy(logits.float(), target, reduction="sum")

    @torch.no_grad()
    def generate(
        self,
        z: torch.Tensor,
        sample: bool = False,
        max_tokens: int | None = None,
        use_cache: bool = True,
    ) -> list[list[int]]:
        """Each row's token sequence, up to EOS or ``max_tokens`` (default: the decoder's cap):
        greedy, or sampled from the softmax with ``sample``. Runs one position per token on
        cached keys and values (`_cached_step`); ``use_cache=False``: a full pass over the
        prefix per token (the reference the cache is tested and timed against)."""
        cap = min(self.max_tokens, max_tokens or self.max_tokens)
        n = z.shape[0]
        tokens = torch.zeros(n, cap, dtype=torch.long, device=z.device)
        done = torch.zeros(n, dtype=torch.bool, device=z.device)
        lengths = torch.full((n,), cap, dtype=torch.long, device=z.device)
        cache: list[tuple[torch.Tensor, torch.Tensor]] = []
        x = self.prefix(z)[:, None] + self.position[:1]
        for step in range(cap):
            if use_cache:
                logits = self.out(self.norm(self._cached_step(x, cache)))[:, -1].float()
            else:
                logits = self.forward(z, tokens[:, :step])[:, -1].float()
            nxt = torch.multinomial(torch.softmax(logits, -1), 1)[:, 0] if sample else logits.argmax(-1)
            ended = (nxt == self.eos) & ~done
            lengths[ended] = step
            done |= ended
            if bool(done.all()):
                break
            tokens[:, step] = nxt.clamp(max=self.vocab_size - 1)
            x = self.embed(tokens[:, step : step + 1]) + self.position[step + 1 : step + 2]
        return [tokens[i, : int(lengths[i])].tolist() for i in range(n)]

    def _cached_step(self, x: torch.Tensor, cache: list[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
        """The transformer's output ``(N, 1, width)`` at the newest position ``x`` ``(N, 1, width)``
        given the earlier positions' keys and values in ``cache`` (one pair per layer, extended
        here): each `nn.TransformerEncoderLayer`'s pre-norm arithmetic on its own weights."""
        for i, layer in enumerate(self.blocks.layers):
            attention = layer.self_attn
            n, width = x.shape[0], attention.embed_dim
            qkv = nn.functional.linear(layer.norm1(x), attention.in_proj_weight, attention.in_proj_bias)
            # (N, 1, 3 * width) -> 3 x (N, heads, 1, width / heads)
            q, k, v = qkv.reshape(n, 1, 3, attention.num_heads, -1).permute(2, 0, 3, 1, 4)
            if i < len(cache):
                k, v = torch.cat([cache[i][0], k], dim=2), torch.cat([cache[i][1], v], dim=2)
                cache[i] = (k, v)
            else:
                cache.append((k, v))
            mixed = nn.functional.scaled_dot_product_attention(q, k, v)  # the newest sees all before it
            x = x + attention.out_proj(mixed.transpose(1, 2).reshape(n, 1, width))
            x = x + layer.linear2(layer.activation(layer.linear1(layer.norm2(x))))
        return x
