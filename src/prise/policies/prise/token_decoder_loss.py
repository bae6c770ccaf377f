"""The few-shot decoder term of PRISE stage III, computed two ways that give the same value.

loss_ft_decoder (Zheng et al., 2024, Eq. 6) is, per sample,

    E_{xi ~ pi}[ sum_{i < min(K, L_xi)} w * L_act(psi(sg(z_{t+i}), e_{xi[i]}), a_{t+i}) ]

over every token xi of the vocabulary V. A token enters step i only through its code xi[i], one
of C codes, so psi is needed once per (step, code), not once per (step, token):
`per_code_decoder_loss` decodes C codes per step and gathers, `per_token_decoder_loss` decodes
every token directly (|V| / C times the decoder work; kept as the reference the tests and
``bench/stage3.py`` compare against).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

StepLoss = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]  # (z, e, a) -> per-step loss
CodeLosses = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (z, a) -> (..., C), every code's loss


def _horizon(horizon: int, valid: torch.Tensor, codes_table: torch.Tensor) -> int:
    return min(horizon, valid.shape[1], codes_table.shape[1])  # no token is longer than the table


def per_code_decoder_loss(
    code_losses: CodeLosses,
    z: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    codes_table: torch.Tensor,
    token_lengths: torch.Tensor,
    horizon: int,
) -> torch.Tensor:
    """Per-sample, per-token decoder loss ``(B, V)``, decoding each code once per step.

    Args:
        code_losses: the decoder's per-step loss for every code, ``(z (..., D), a (..., A)) ->
            (..., C)`` (`ActionRepresentation.code_losses`).
        z: ``(B, K+1, D)`` latents ``z_t .. z_{t+K}``.
        actions: ``(B, K+1, A)`` actions ``a_t .. a_{t+K}``.
        valid: ``(B, K+1)`` False past the episode end.
        codes_table: ``(V, L_max)`` each token's codes (padded).
        token_lengths: ``(V,)`` each token's length.
        horizon: ``K``, the most steps of a token the loss covers.
    """
    b, h = z.shape[0], _horizon(horizon, valid, codes_table)
    v = codes_table.shape[0]
    per_code = code_losses(z[:, :h], actions[:, :h])  # (B, H, C): psi once per step and code
    index = codes_table[:, :h].T[None].expand(b, h, v)  # (B, H, V): token v's code at step i
    per_step = per_code.gather(2, index)
    mask = (token_lengths[None, :] > torch.arange(h, device=z.device)[:, None])[None] & valid[:, :h, None]
    return (per_step * mask).sum(1)


def per_token_decoder_loss(
    step_loss: StepLoss,
    codebook: torch.Tensor,
    z: torch.Tensor,
    actions: torch.Tensor,
    valid: torch.Tensor,
    codes_table: torch.Tensor,
    token_lengths: torch.Tensor,
    horizon: int,
) -> torch.Tensor:
    """`per_code_decoder_loss` computed directly: every token decoded at every step."""
    b, h, v = z.shape[0], _horizon(horizon, valid, codes_table), codes_table.shape[0]
    per_token = z.new_zeros(b, v)
    for i in range(h):
        e = codebook[codes_table[:, i]]  # (V, E)
        zi = z[:, i, None].expand(b, v, z.shape[-1])
        ai = actions[:, i, None].expand(b, v, actions.shape[-1])
        loss = step_loss(zi, e[None].expand(b, v, e.shape[-1]), ai)  # (B, V)
        mask = (token_lengths > i)[None] & valid[:, i, None]
        per_token = per_token + loss * mask
    return per_token
