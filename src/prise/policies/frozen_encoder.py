"""What a policy on the frozen stage-I encoder G does to act: encode each new observation into
per-step tokens and a token window into ``z_t``, without gradients (G never trains there)."""

from __future__ import annotations

from typing import Any

import torch

from prise.core.config_error import ConfigError
from prise.nn.state_encoder import StateEncoder


def caches_latents(wanted: bool | None, dm: Any) -> bool:
    """Whether a policy on the frozen G trains from per-step tables of its demos (``wanted``: its
    ``cache_latents``; ``None``: whenever ``dm``'s inputs are not augmented, since augmented ones
    change every epoch); a `ConfigError` when it is asked for augmented inputs."""
    if wanted and dm.augments:  # cached latents would be of unaugmented images
        raise ConfigError(
            "model.init_args.cache_latents=true needs unaugmented inputs: set "
            "data.init_args.shift_pad=0 and color_jitter=0 (or leave cache_latents unset)"
        )
    return not dm.augments if wanted is None else bool(wanted)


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
