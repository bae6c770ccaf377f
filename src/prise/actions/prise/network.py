"""The stage-I PRISE network as one torch module: the state encoder G (`StateEncoder`, which it
extends), action encoder, quantizer F, latent dynamics T with BYOL heads, and the action decoder
psi (Zheng et al., 2024, Sec. 4.1)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import torch
from torch import nn

from prise.actions.prise.action_encoder import ActionEncoder
from prise.actions.prise.decoders import DeterministicDecoder, GMMDecoder
from prise.actions.prise.latent_dynamics import BYOLHeads, LatentDynamics
from prise.actions.prise.quantizer import VectorQuantizer
from prise.nn.state_encoder import EncoderSpec, StateEncoder, encoder_parts

DecoderKind = Literal["deterministic", "gmm"]


LossForm = Literal["mean", "authors"]


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1)


@dataclass(frozen=True)
class NetworkSpec(EncoderSpec):
    """PRISE's stage-I network: the state encoder's spec (`EncoderSpec`: ``encoders``,
    ``latent_dim``, ``depth``, ``heads``, ``dropout``) and the representation's: the quantizer and
    the decoder psi. Defaults are the paper's (Zheng et al., 2024, App. B: C = 10 codes).

    Args:
        encoders: per observation key, ``drq``, ``resnet_film``, ``mlp`` or ``linear`` (see `EncoderSpec`).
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

    num_codes: int = 10
    code_dim: int = 64
    vq_beta: float = 0.25
    restart_dead_codes: bool = True
    decoder: DecoderKind = "deterministic"
    decoder_hidden: int = 1024
    gmm_modes: int = 5


PAPER_NETWORK = NetworkSpec()  # the paper's sizes, stage I's default `network`


def make_decoder(
    kind: DecoderKind, latent_dim: int, code_dim: int, action_dim: int, gmm_modes: int, hidden_dim: int
) -> nn.Module:
    """psi: the deterministic (L1) or GMM (NLL) action decoder, a 3-layer MLP of ``hidden_dim``."""
    if kind == "deterministic":
        return DeterministicDecoder(latent_dim, code_dim, action_dim, hidden_dim)
    if kind == "gmm":
        return GMMDecoder(latent_dim, code_dim, action_dim, gmm_modes, hidden_dim)
    raise ValueError(f"decoder must be 'deterministic' or 'gmm', got {kind!r}")


class PriseModel(StateEncoder):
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
        super().__init__(*encoder_parts(obs_shapes, task_emb_dim, history, spec), history)  # G
        self.spec = spec
        self.action_encoder = ActionEncoder(spec.latent_dim, action_dim, spec.code_dim)
        self.quantizer = VectorQuantizer(spec.num_codes, spec.code_dim, spec.vq_beta, spec.restart_dead_codes)
        self.dynamics = LatentDynamics(spec.latent_dim, spec.code_dim)
        self.byol = BYOLHeads(spec.latent_dim)
        self.decoder = make_decoder(
            spec.decoder, spec.latent_dim, spec.code_dim, action_dim, spec.gmm_modes, spec.decoder_hidden
        )

    # --- stage-I losses ------------------------------------------------------------------------
    def pretrain_losses(
        self, batch: Mapping[str, Any], dynamics: bool = True, form: LossForm = "mean"
    ) -> dict[str, torch.Tensor]:
        """The stage-I loss terms on a batch of windows (see :mod:`prise.data.windows`);
        ``dynamics=False`` skips ``loss_dyn`` (0), the paper's ablation without forward dynamics.

        ``form`` is how each term is reduced over steps and action dimensions (Eq. 4 does not say):
        ``mean``, a mean over steps of ``-cos`` and of the L1 summed over action dimensions;
        ``authors``, as the authors' ``prise_agent.py``: ``2 - 2 cos`` (their ``dynamics_loss``)
        summed over the K predicted steps, the L1 averaged over action dimensions and summed over
        the K steps ``a_t .. a_{t+K-1}``, and the VQ loss summed over the K steps."""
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
        per_step = self.decoder.loss(z, e, actions)  # (B, K+1)
        loss_act_decode = masked_mean(per_step, valid)
        if form == "authors":
            steps = max(z.shape[1] - 1, 1)
            loss_dyn = sum(
                (masked_mean(2 + 2 * t, m) for t, m in zip(terms, masks, strict=True)), z.new_zeros(())
            )
            if isinstance(self.decoder, DeterministicDecoder):
                per_step = per_step / actions.shape[-1]  # F.l1_loss: the mean over action dimensions
            loss_act_decode = sum(masked_mean(per_step[:, k], valid[:, k]) for k in range(steps))
            loss_vq = loss_vq * steps
        elif form != "mean":
            raise ValueError(f"loss form {form!r}: expected 'mean' or 'authors'")
        return {
            "loss_dyn": loss_dyn,
            "loss_act_decode": loss_act_decode,
            "loss_vq": loss_vq,
            "codes": codes[valid],
            "queries": q.detach()[valid],  # for dead-code restarts
        }

    # --- stage II and III: one code per step ------------------------------------------------------
    def step_codes(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The code of each step ``(...,)`` from its latent ``(..., D)`` and action ``(..., A)``."""
        return self.quantizer.codes_of(self.action_encoder(z, actions))
