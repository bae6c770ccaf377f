"""The paper's code-collapse diagnostic zeta (Zheng et al., 2024, Sec. 5.4 / App. C).

zeta is the mean pairwise distance between the actions the decoder psi produces from different
codes at the same latent state z_t: near 0 when psi ignores the code (every code decodes to the
same action, so the codes carry no skill information), large when codes are distinct. The paper
reports 72.42 with forward dynamics and 14.53 without on LIBERO.

- deterministic decoder: squared L2 distance between psi(z, e_i) and psi(z, e_j);
- GMM decoder: KL(psi(.|z, e_i) || psi(.|z, e_j)), estimated by Monte Carlo (mixtures have no
  closed form), as in the paper.

Averaged over ordered pairs i != j and over the given latents.
"""

from __future__ import annotations

import torch
from torch import nn

from prise.actions.prise.decoders import DeterministicDecoder, GMMDecoder


def _gmm_log_prob(
    logits: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, x: torch.Tensor
) -> torch.Tensor:
    """log p(x) under mixtures ``(..., M)``, ``(..., M, A)``; ``x (S, ..., A)`` -> ``(S, ...)``."""
    comp = torch.distributions.Normal(mean, std).log_prob(x[..., None, :]).sum(-1)  # (S, ..., M)
    return torch.logsumexp(torch.log_softmax(logits, -1) + comp, -1)


@torch.no_grad()
def code_collapse_zeta(
    decoder: nn.Module, z: torch.Tensor, codebook: torch.Tensor, samples: int = 64, seed: int = 0
) -> float:
    """zeta of ``decoder`` over latents ``z (N, D)`` and codes ``codebook (C, E)``.

    Args:
        decoder: a `DeterministicDecoder` or `GMMDecoder`.
        z: latent states to evaluate at.
        codebook: the code vectors.
        samples: Monte-Carlo samples per distribution (GMM only).
        seed: seed of those samples.
    """
    n, c = z.shape[0], codebook.shape[0]
    if c < 2 or n == 0:
        return 0.0
    zc = z[:, None].expand(n, c, z.shape[-1])
    ec = codebook[None].expand(n, c, codebook.shape[-1])
    off_diagonal = ~torch.eye(c, dtype=torch.bool, device=z.device)
    if isinstance(decoder, DeterministicDecoder):
        a = decoder(zc, ec).float()  # (N, C, A)
        dist = (a[:, :, None] - a[:, None, :]).pow(2).sum(-1)  # (N, C, C)
        return float(dist[:, off_diagonal].mean())
    if isinstance(decoder, GMMDecoder):
        logits, mean, std = decoder.params(zc, ec)  # (N, C, M), (N, C, M, A)
        g = torch.Generator(device="cpu").manual_seed(seed)
        comp = torch.multinomial(
            torch.softmax(logits.reshape(-1, logits.shape[-1]).cpu(), -1), samples, True, generator=g
        )
        comp = comp.reshape(n, c, samples).permute(2, 0, 1).to(z.device)  # (S, N, C)
        idx = comp[..., None, None].expand(samples, n, c, 1, mean.shape[-1])
        mu = mean[None].expand(samples, *mean.shape).gather(-2, idx).squeeze(-2)
        sd = std[None].expand(samples, *std.shape).gather(-2, idx).squeeze(-2)
        noise = torch.randn(mu.shape, generator=g).to(z.device)
        x = mu + sd * noise  # (S, N, C, A): samples of code i's distribution
        log_p_own = _gmm_log_prob(logits, mean, std, x)  # (S, N, C)
        # log p_j(x_i) for every pair: evaluate code j's mixture at code i's samples
        xi = x[:, :, :, None].expand(samples, n, c, c, x.shape[-1])
        log_p_other = _gmm_log_prob(logits[:, None], mean[:, None], std[:, None], xi)  # (S, N, C_i, C_j)
        kl = (log_p_own[..., None] - log_p_other).mean(0)  # (N, C_i, C_j)
        return float(kl[:, off_diagonal].mean())
    raise TypeError(f"zeta needs a DeterministicDecoder or GMMDecoder, got {type(decoder).__name__}")
