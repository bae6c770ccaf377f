"""What a policy on the frozen stage-I encoder G does to act: encode each new observation into
per-step tokens and a token window into ``z_t``, without gradients (G never trains there)."""

from __future__ import annotations

import torch

from prise.nn.state_encoder import StateEncoder


class FrozenEncoderActing:
    """``step_tokens`` and ``latent_from_tokens`` (`prise.policies.latent_agent.LatentPolicy`)
    through a frozen ``encoder``."""

    encoder: StateEncoder

    @torch.no_grad()
    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Per-step modality tokens ``(N, L, M, D)`` of observations ``obs[key]: (N, L, ...)``."""
        return self.encoder.obs_encoder(obs, task_emb)

    @torch.no_grad()
    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """``z_t`` ``(N, D)`` of a ``T``-step token window."""
        return self.encoder.transformer.latest(tokens)
