"""ACT, the action chunking transformer (Zhao et al., RSS 2023, "Learning Fine-Grained Bimanual
Manipulation with Low-Cost Hardware"), as a torch module over our observation features.

A conditional VAE:

- the style encoder q(s | o_t, a_{t:t+k}) is a transformer encoder over [CLS, the observation
  latent z_t, the k ground-truth actions] (with learned positions); CLS gives the mean and
  log-variance of a style variable s;
- the chunk decoder p(a_{t:t+k} | o_t, s) is a transformer encoder over the observation tokens
  and s, read by a transformer decoder with k learned queries, one action per query.

At test time s = 0 (the prior's mean). Where ours differs from the paper's: observations enter
as our per-modality tokens and the temporal transformer's z_t (the same encoders as PRISE's, so
"ACT pretrained" can use PRISE's stage-I encoder), not ResNet-18 feature maps with 2-d sine
positions; the proprio token is z_t; sizes are ours (docs/FIDELITY.md).
"""

from __future__ import annotations

import torch
from torch import nn


def _encoder(width: int, layers: int, heads: int, dropout: float) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(width, heads, 4 * width, dropout, batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ActNetwork(nn.Module):
    """ACT's CVAE over observation tokens.

    Args:
        token_dim: width of the observation tokens (and of z_t).
        action_dim: width of actions.
        chunk_size: ``k``, actions predicted per query.
        memory_tokens: observation tokens per sample (z_t and the current step's modality tokens).
        hidden_dim: transformer width.
        style_dim: width of the style variable s (ACT: 32).
        encoder_layers: layers of the style encoder and of the observation encoder (ACT: 4).
        decoder_layers: layers of the chunk decoder (ACT: 7; LeRobot runs 1).
        heads: attention heads.
        dropout: transformer dropout (ACT: 0.1).
    """

    def __init__(
        self,
        token_dim: int,
        action_dim: int,
        chunk_size: int,
        memory_tokens: int,
        hidden_dim: int = 256,
        style_dim: int = 32,
        encoder_layers: int = 4,
        decoder_layers: int = 1,
        heads: int = 8,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        self.chunk_size, self.style_dim = chunk_size, style_dim
        # style encoder q(s | z_t, a_{t:t+k})
        self.cls = nn.Parameter(torch.zeros(1, 1, hidden_dim))
        self.style_obs = nn.Linear(token_dim, hidden_dim)
        self.style_action = nn.Linear(action_dim, hidden_dim)
        self.style_pos = nn.Parameter(torch.randn(1, chunk_size + 2, hidden_dim) * 0.02)
        self.style_encoder = _encoder(hidden_dim, encoder_layers, heads, dropout)
        self.style_head = nn.Linear(hidden_dim, 2 * style_dim)
        # chunk decoder p(a_{t:t+k} | observation tokens, s)
        self.memory_in = nn.Linear(token_dim, hidden_dim)
        self.style_in = nn.Linear(style_dim, hidden_dim)
        self.memory_pos = nn.Parameter(torch.randn(1, memory_tokens + 1, hidden_dim) * 0.02)
        self.memory_encoder = _encoder(hidden_dim, encoder_layers, heads, dropout)
        self.queries = nn.Parameter(torch.randn(1, chunk_size, hidden_dim) * 0.02)
        layer = nn.TransformerDecoderLayer(
            hidden_dim, heads, 4 * hidden_dim, dropout, batch_first=True, norm_first=True
        )
        self.decoder = nn.TransformerDecoder(layer, decoder_layers)
        self.action_head = nn.Linear(hidden_dim, action_dim)

    def style(
        self, z: torch.Tensor, actions: torch.Tensor, valid: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance ``(B, S)`` of q(s | z_t, a_{t:t+k}); steps past the episode end
        (``valid`` False) are masked out of the attention, as ACT masks its padding."""
        b = z.shape[0]
        tokens = torch.cat(
            [self.cls.expand(b, -1, -1), self.style_obs(z)[:, None], self.style_action(actions)], 1
        )
        pad = torch.cat([valid.new_zeros(b, 2), ~valid], 1)  # CLS and z_t are always there
        out = self.style_encoder(tokens + self.style_pos, src_key_padding_mask=pad)
        mu, logvar = self.style_head(out[:, 0]).chunk(2, -1)
        return mu, logvar

    def decode(self, memory: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """The action chunk ``(B, k, A)`` from observation tokens ``(B, N, D)`` and style ``(B, S)``."""
        tokens = torch.cat([self.style_in(s)[:, None], self.memory_in(memory)], 1)
        encoded = self.memory_encoder(tokens + self.memory_pos[:, : tokens.shape[1]])
        out = self.decoder(self.queries.expand(memory.shape[0], -1, -1), encoded)
        return self.action_head(out)

    def forward(
        self, memory: torch.Tensor, z: torch.Tensor, actions: torch.Tensor, valid: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Training pass: ``(chunk (B, k, A), mu, logvar)`` with s drawn by reparameterization."""
        mu, logvar = self.style(z, actions, valid)
        s = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        return self.decode(memory, s), mu, logvar

    def act(self, memory: torch.Tensor) -> torch.Tensor:
        """Test-time chunk with s = 0, the prior's mean."""
        return self.decode(memory, memory.new_zeros(memory.shape[0], self.style_dim))


def chunk_l1(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """ACT's reconstruction term: L1 over the chunk, averaged over action dimensions and the valid
    steps (steps past the episode end do not count)."""
    err = (pred.float() - target.float()).abs().mean(-1)  # (B, k)
    mask = valid.to(err.dtype)
    return (err * mask).sum() / mask.sum().clamp(min=1)


def kl_to_standard_normal(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)), summed over the style dimensions, mean over the batch."""
    return (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
