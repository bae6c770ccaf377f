"""The state encoder G (Zheng et al., 2024, Sec. 4.1): per-modality encoders and a block-causal
transformer over T steps; z_t is the output at the last step. Every policy and representation
sees the observations through it, so its spec is its own (`EncoderSpec`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, TypeVar

import torch
from torch import nn

from prise.nn.observation_encoder import EncoderKind, ObservationEncoder
from prise.nn.temporal_transformer import TemporalTransformer

SpecT = TypeVar("SpecT", bound="EncoderSpec")


@dataclass(frozen=True)
class EncoderSpec:
    """Sizes and kinds of the state encoder G. Defaults are the paper's (Zheng et al., 2024,
    App. B: a 4-layer, 8-head transformer) and the authors' code's (``feature_dim: 64``; dropout
    0.1, `nn.TransformerEncoderLayer`'s default). The CPU configs set smaller ones
    (docs/FIDELITY.md).

    Args:
        encoders: per observation key, ``drq`` (84x84 frames), ``resnet_film`` (LIBERO 128x128
            cameras, FiLM on the task), ``mlp`` (low-dim) or ``linear`` (one Linear layer, the
            paper's proprio encoder); unnamed keys get a default by shape.
        latent_dim: ``D``, width of tokens and latent states.
        depth: temporal transformer layers.
        heads: attention heads.
        dropout: transformer dropout.
    """

    encoders: dict[str, EncoderKind] | None = None
    latent_dim: int = 64
    depth: int = 4
    heads: int = 8
    dropout: float = 0.1

    @classmethod
    def of(cls: type[SpecT], value: EncoderSpec | Mapping[str, Any] | None) -> SpecT:
        """A spec from itself, from its dict (as stored in checkpoints), or the defaults. A dict's
        keys that are not this spec's fields are dropped: checkpoints from before the specs were
        split carried the whole PRISE network's fields in every module."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        data = value if isinstance(value, Mapping) else asdict(value)
        names = {f.name for f in fields(cls)}
        kept = {k: v for k, v in data.items() if k in names}
        if "decoder_hidden" in names:
            kept.setdefault("decoder_hidden", 256)  # checkpoints from before the field had 256
        return cls(**kept)

    def to_dict(self) -> dict[str, Any]:
        """Plain types only: checkpoints must load with torch's ``weights_only``."""
        out = asdict(self)
        out["encoders"] = dict(self.encoders) if self.encoders else None
        return out


def encoder_parts(
    obs_shapes: Mapping[str, Sequence[int]], task_emb_dim: int, history: int, spec: EncoderSpec
) -> tuple[ObservationEncoder, TemporalTransformer]:
    """G's two parts, built from ``spec``: per-modality encoders and the block-causal transformer."""
    obs_encoder = ObservationEncoder(obs_shapes, task_emb_dim, spec.latent_dim, spec.encoders)
    transformer = TemporalTransformer(
        spec.latent_dim, history, obs_encoder.num_modalities, spec.depth, spec.heads, spec.dropout
    )
    return obs_encoder, transformer


class StateEncoder(nn.Module):
    """G: ``z_t`` from the T-step history of observations, each frame encoded once.

    Args:
        obs_encoder: the per-modality encoders (one token per modality and step).
        transformer: the block-causal transformer over T steps of tokens.
        history: ``T``, steps behind each latent state.
    """

    def __init__(
        self, obs_encoder: ObservationEncoder, transformer: TemporalTransformer, history: int
    ) -> None:
        super().__init__()
        self.history, self.obs_encoder, self.transformer = history, obs_encoder, transformer

    @property
    def latent_dim(self) -> int:
        return self.obs_encoder.embed_dim

    def window_latents(self, obs: Mapping[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Latents ``z_t .. z_{t+K}`` ``(B, K+1, D)`` of windows with ``T+K`` frames.

        Every frame is encoded once; the transformer then runs on the ``K+1`` sliding ``T``-step
        histories, so ``z_{t+k}`` sees exactly ``o_{t+k-T+1} .. o_{t+k}``.
        """
        tokens = self.obs_encoder(obs, task_emb)  # (B, T+K, M, D)
        b, steps, m, d = tokens.shape
        k1 = steps - self.history + 1
        if k1 < 1:
            raise ValueError(f"windows have {steps} frames; need at least history={self.history}")
        windows = tokens.unfold(1, self.history, 1).permute(0, 1, 4, 2, 3)  # (B, K+1, T, M, D)
        z = self.transformer.latest(windows.reshape(b * k1, self.history, m, d))
        return z.reshape(b, k1, d)

    @torch.no_grad()
    def episode_latents(
        self, obs: Mapping[str, torch.Tensor], task_emb: torch.Tensor | None, chunk: int = 512
    ) -> torch.Tensor:
        """``z_t`` ``(L, D)`` of every step of an episode (``obs[key]: (L, ...)``, ``task_emb: (E,)``),
        each from its start-padded T-step history, as in training."""
        length = next(iter(obs.values())).shape[0]
        emb = task_emb[None] if task_emb is not None else None
        tokens = self.obs_encoder({k: v[None] for k, v in obs.items()}, emb)[0]  # (L, M, D), each frame once
        # each step's start-padded T-step history, as training windows pad (prise.data.windows)
        steps = torch.arange(length, device=tokens.device)
        hist = (steps[:, None] + torch.arange(1 - self.history, 1, device=tokens.device)[None]).clamp(min=0)
        return torch.cat(
            [self.transformer.latest(tokens[hist[s : s + chunk]]) for s in range(0, length, chunk)]
        )
