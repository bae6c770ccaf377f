"""The stage-I PRISE network as one torch module: state encoder G, action encoder, quantizer F,
latent dynamics T with BYOL heads, and the action decoder psi (Zheng et al., 2024, Sec. 4.1)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import torch
from torch import nn

from prise.actions.prise.action_encoder import ActionEncoder
from prise.actions.prise.decoders import DeterministicDecoder, GMMDecoder
from prise.actions.prise.latent_dynamics import BYOLHeads, LatentDynamics
from prise.actions.prise.quantizer import VectorQuantizer
from prise.nn.observation_encoder import EncoderKind, ObservationEncoder
from prise.nn.temporal_transformer import TemporalTransformer

DecoderKind = Literal["deterministic", "gmm"]


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1)


@dataclass(frozen=True)
class NetworkSpec:
    """Sizes and kinds of the PRISE network, the one place they are declared.

    Stage I builds all of it; the BC and ACT baselines build its state encoder (``encoders``,
    ``latent_dim``, ``depth``, ``heads``, ``dropout``). Defaults are the paper's (Zheng et al.,
    2024, App. B: a 4-layer, 8-head transformer, C = 10 codes).

    Args:
        encoders: per observation key, ``drq`` (84x84 frames), ``resnet_film`` (LIBERO 128x128
            cameras, FiLM on the task), ``mlp`` (low-dim) or ``linear`` (one Linear layer, the
            paper's proprio encoder); unnamed keys get a default by shape.
        latent_dim: ``D``, width of tokens and latent states.
        depth: temporal transformer layers.
        heads: attention heads.
        dropout: transformer dropout.
        num_codes: ``C``, codebook size.
        code_dim: width of a code vector.
        vq_beta: VQ commitment weight.
        restart_dead_codes: re-seed codes that fall out of use.
        decoder: ``deterministic`` (L1; scripted MetaWorld demos) or ``gmm`` (NLL; human LIBERO demos).
        decoder_hidden: hidden width of the decoder psi, a 3-layer MLP (paper: 1024).
        gmm_modes: mixture components of the GMM decoder.
    """

    encoders: dict[str, EncoderKind] | None = None
    latent_dim: int = 256
    depth: int = 4
    heads: int = 8
    dropout: float = 0.1
    num_codes: int = 10
    code_dim: int = 64
    vq_beta: float = 0.25
    restart_dead_codes: bool = True
    decoder: DecoderKind = "deterministic"
    decoder_hidden: int = 1024
    gmm_modes: int = 5

    @staticmethod
    def of(value: NetworkSpec | Mapping[str, Any] | None) -> NetworkSpec:
        """A spec from itself, from its dict (as stored in checkpoints), or the defaults."""
        if value is None:
            return NetworkSpec()
        if isinstance(value, NetworkSpec):
            return value
        fields = dict(value)
        fields.setdefault("decoder_hidden", 256)  # checkpoints from before the field had 256
        return NetworkSpec(**fields)

    def to_dict(self) -> dict[str, Any]:
        """Plain types only: checkpoints must load with torch's ``weights_only``."""
        out = asdict(self)
        out["encoders"] = dict(self.encoders) if self.encoders else None
        return out


PAPER_NETWORK = NetworkSpec()  # the paper's sizes, the default of every module's `network`


def make_decoder(
    kind: DecoderKind, latent_dim: int, code_dim: int, action_dim: int, gmm_modes: int, hidden_dim: int
) -> nn.Module:
    """psi: the deterministic (L1) or GMM (NLL) action decoder, a 3-layer MLP of ``hidden_dim``."""
    if kind == "deterministic":
        return DeterministicDecoder(latent_dim, code_dim, action_dim, hidden_dim)
    if kind == "gmm":
        return GMMDecoder(latent_dim, code_dim, action_dim, gmm_modes, hidden_dim)
    raise ValueError(f"decoder must be 'deterministic' or 'gmm', got {kind!r}")


def state_encoder(
    obs_shapes: Mapping[str, Sequence[int]], task_emb_dim: int, history: int, spec: NetworkSpec
) -> tuple[ObservationEncoder, TemporalTransformer]:
    """G: per-modality encoders and the block-causal temporal transformer (``z_t`` from T steps),
    built from the encoder fields of ``spec``."""
    obs_encoder = ObservationEncoder(obs_shapes, task_emb_dim, spec.latent_dim, spec.encoders)
    transformer = TemporalTransformer(
        spec.latent_dim, history, obs_encoder.num_modalities, spec.depth, spec.heads, spec.dropout
    )
    return obs_encoder, transformer


class PriseModel(nn.Module):
    """All stage-I parts, with the window-level losses and whole-episode code encoding.

    Args:
        obs_shapes: per-step shape of every observation key.
        action_dim: width of actions.
        task_emb_dim: width of ``task_emb`` (0: no task token).
        history: ``T``, steps behind each latent state.
        spec: the network sizes and kinds.
    """

    def __init__(
        self,
        obs_shapes: Mapping[str, Sequence[int]],
        action_dim: int,
        task_emb_dim: int,
        history: int,
        spec: NetworkSpec,
    ) -> None:
        super().__init__()
        self.history, self.spec = history, spec
        self.obs_encoder, self.transformer = state_encoder(obs_shapes, task_emb_dim, history, spec)
        self.action_encoder = ActionEncoder(spec.latent_dim, action_dim, spec.code_dim)
        self.quantizer = VectorQuantizer(spec.num_codes, spec.code_dim, spec.vq_beta, spec.restart_dead_codes)
        self.dynamics = LatentDynamics(spec.latent_dim, spec.code_dim)
        self.byol = BYOLHeads(spec.latent_dim)
        self.decoder = make_decoder(
            spec.decoder, spec.latent_dim, spec.code_dim, action_dim, spec.gmm_modes, spec.decoder_hidden
        )

    # --- the state encoder G ------------------------------------------------------------------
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

    # --- stage-I losses ------------------------------------------------------------------------
    def pretrain_losses(self, batch: Mapping[str, Any], dynamics: bool = True) -> dict[str, torch.Tensor]:
        """The stage-I loss terms on a batch of windows (see :mod:`prise.data.windows`);
        ``dynamics=False`` skips ``loss_dyn`` (0), the paper's ablation without forward dynamics."""
        z = self.window_latents(batch["obs"], batch.get("task_emb"))  # (B, K+1, D)
        actions, valid = batch["actions"], batch["valid"]
        q = self.action_encoder(z, actions)
        e, codes, loss_vq = self.quantizer(q, valid)
        # loss_dyn (Eq. 2): roll T(z, e) K steps from z_t; -cos(Q(P(z_hat_{t+k})), sg(P(z_{t+k}))).
        z_hat, terms, masks = z[:, 0], [], []
        for k in range(1, z.shape[1] if dynamics else 1):
            z_hat = self.dynamics(z_hat, e[:, k - 1])
            terms.append(self.byol.loss(z_hat, z[:, k]))
            masks.append(valid[:, k])
        loss_dyn = masked_mean(torch.stack(terms, 1), torch.stack(masks, 1)) if terms else z.new_zeros(())
        # loss_act_decode (Eq. 3): psi(z_t, e_t) reconstructs a_t (L1, or GMM negative log-likelihood).
        loss_act_decode = masked_mean(self.decoder.loss(z, e, actions), valid)
        return {
            "loss_dyn": loss_dyn,
            "loss_act_decode": loss_act_decode,
            "loss_vq": loss_vq,
            "codes": codes[valid],
            "queries": q.detach()[valid],  # for dead-code restarts
        }

    # --- stage II: one code per step of whole episodes -------------------------------------------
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

    @torch.no_grad()
    def episode_codes(
        self,
        obs: Mapping[str, torch.Tensor],
        actions: torch.Tensor,
        task_emb: torch.Tensor | None,
        chunk: int = 512,
    ) -> torch.Tensor:
        """Codes ``(L,)`` of an episode: ``obs[key]: (L, ...)``, ``actions: (L, A)``, ``task_emb: (E,)``."""
        z = self.episode_latents(obs, task_emb, chunk)
        return self.quantizer.codes_of(self.action_encoder(z, actions))
