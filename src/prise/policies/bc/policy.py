"""`BCPolicy`: the paper's behaviour-cloning baselines over raw actions.

``pretrained=None`` trains the state encoder from scratch ("BC scratch"); with a stage-I
checkpoint it starts from PRISE's pretrained encoder, frozen or fine-tuned ("BC pretrained").
The action head is a deterministic MLP (L1) or a GMM, as the stage-I decoders.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from prise.actions.prise.network import DecoderKind, make_decoder, masked_mean
from prise.actions.prise.stage1_record import baseline_encoder
from prise.nn.state_encoder import EncoderSpec
from prise.policies.bc.agent import ActionAgent
from prise.training.module import PriseLightningModule


@dataclass(frozen=True)
class BCNetworkSpec(EncoderSpec):
    """BC's network: the from-scratch state encoder (`EncoderSpec`) and the action head, a 3-layer
    MLP like PRISE's decoder psi that sees z_t only.

    Args:
        encoders: per observation key, ``drq``, ``resnet_film``, ``mlp`` or ``linear`` (see `EncoderSpec`).
        latent_dim: ``D``, width of tokens and latent states.
        depth: temporal transformer layers.
        heads: attention heads.
        dropout: transformer dropout.
        decoder: ``deterministic`` (L1) or ``gmm`` (NLL) action head.
        decoder_hidden: hidden width of the head (paper: 1024).
        gmm_modes: mixture components of the GMM head.
    """

    decoder: DecoderKind = "deterministic"
    decoder_hidden: int = 1024
    gmm_modes: int = 5


class BCPolicy(PriseLightningModule):
    """Behaviour cloning of a_t from the T-step observation history.

    Args:
        pretrained: a stage-I checkpoint whose state encoder to start from (``None``: from scratch).
        freeze_encoder: keep a pretrained encoder fixed (only the action head learns).
        network: the from-scratch state encoder's sizes (``encoders``, ``latent_dim``, ``depth``,
            ``heads``, ``dropout``) and the action head (``decoder``, ``gmm_modes``); a pretrained
            encoder keeps the stage-I sizes.
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        data_spec: what the data looks like; `prise` links it from the datamodule.
        stage1: filled in from ``pretrained`` and saved, so checkpoints rebuild without the
            stage-I file; leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        freeze_encoder: bool = False,
        network: BCNetworkSpec = BCNetworkSpec(),  # noqa: B008 (frozen, never mutated)
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
        stage1: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        spec = BCNetworkSpec.of(network)
        self.save_hyperparameters()
        self.hparams["network"] = spec.to_dict()
        record, data_spec, self.obs_encoder, self.transformer = baseline_encoder(
            pretrained, stage1, freeze_encoder, spec, data_spec, "BCPolicy"
        )
        if record is not None:
            self.hparams["stage1"] = record
        latent_dim = self.obs_encoder.embed_dim
        self.hparams["data_spec"] = data_spec
        self.history = int(data_spec["history"])
        # The head sees z_t only; a 1-wide zero "code" keeps the stage-I decoder classes reusable.
        self.code_dim = 1
        self.head = make_decoder(
            spec.decoder,
            latent_dim,
            self.code_dim,
            data_spec["action_dim"],
            spec.gmm_modes,
            spec.decoder_hidden,
        )

    @property
    def method_name(self) -> str:  # type: ignore[override]
        if self.hparams.stage1 is None:
            return "bc_scratch"
        return "bc_pretrained_frozen" if self.hparams.freeze_encoder else "bc_pretrained"

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Per-step modality tokens ``(N, L, M, D)`` of observations ``obs[key]: (N, L, ...)``."""
        return self.obs_encoder(obs, task_emb)

    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """``z_t`` ``(N, D)`` of a ``T``-step token window."""
        return self.transformer.latest(tokens)

    def act_from_latent(self, z: torch.Tensor) -> torch.Tensor:
        """The action for latents ``z`` (the head's own ``act``)."""
        return self.head.act(z, z.new_zeros(*z.shape[:-1], self.code_dim))

    def make_agent(self, task_emb: np.ndarray | None) -> ActionAgent:  # type: ignore[override]
        """One action per step from the T-step history."""
        return ActionAgent(self, task_emb, self.history, self.device)

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        obs = {k: v[:, : self.history] for k, v in batch["obs"].items()}  # o_{t-T+1} .. o_t
        z = self.latent_from_tokens(self.step_tokens(obs, batch.get("task_emb")))
        code = z.new_zeros(z.shape[0], self.code_dim)
        loss_act = masked_mean(self.head.loss(z, code, batch["actions"][:, 0]), batch["valid"][:, 0])
        logged = {"loss_act": loss_act}
        if split == "val":
            logged["first_action_l1"] = self.first_action_l1(z, batch["actions"][:, 0])
        self.log_losses(split, logged, z.shape[0], prog_bar="loss_act")
        return loss_act

    @torch.no_grad()
    def first_action_l1(self, z: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """L1 (mean over action dimensions) of the action a rollout plays for latents ``z`` against
        ``action``: the validation number ACT and PRISE log too (the few-shot budget's choice)."""
        return (self.act_from_latent(z).float() - action.float()).abs().mean()
