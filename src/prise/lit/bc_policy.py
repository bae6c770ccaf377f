"""`BCPolicy`: the paper's behaviour-cloning baselines over raw actions.

``pretrained=None`` trains the state encoder from scratch ("BC scratch"); with a stage-I
checkpoint it starts from PRISE's pretrained encoder, frozen or fine-tuned ("BC pretrained").
The action head is a deterministic MLP (L1) or a GMM, as the stage-I decoders.
"""

from __future__ import annotations

from typing import Any, Literal

import torch
from torch import nn

from prise.lit.base import PriseLightningModule
from prise.lit.pretraining import data_spec_of, load_stage1
from prise.nn.decoders import DeterministicDecoder, GMMDecoder
from prise.nn.observation_encoder import EncoderKind, ObservationEncoder
from prise.nn.prise_model import masked_mean
from prise.nn.temporal_transformer import TemporalTransformer


class BCPolicy(PriseLightningModule):
    """Behaviour cloning of a_t from the T-step observation history.

    Args:
        pretrained: a stage-I checkpoint whose state encoder to start from (``None``: from scratch).
        freeze_encoder: keep a pretrained encoder fixed (only the action head learns).
        decoder: ``deterministic`` (L1) or ``gmm`` (NLL) action head.
        gmm_modes: mixture components of the GMM head.
        encoders: per-key encoder kinds for a from-scratch encoder.
        latent_dim: latent width of a from-scratch encoder.
        depth: transformer layers of a from-scratch encoder.
        heads: attention heads of a from-scratch encoder.
        dropout: transformer dropout of a from-scratch encoder.
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        data_spec: filled in from the datamodule; leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        freeze_encoder: bool = False,
        decoder: Literal["deterministic", "gmm"] = "deterministic",
        gmm_modes: int = 5,
        encoders: dict[str, EncoderKind] | None = None,
        latent_dim: int = 64,
        depth: int = 2,
        heads: int = 4,
        dropout: float = 0.0,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.obs_encoder: ObservationEncoder | None = None
        self.transformer: TemporalTransformer | None = None
        self.head: nn.Module | None = None
        if pretrained is not None:
            stage1 = load_stage1(pretrained)
            assert stage1.model is not None
            self.obs_encoder, self.transformer = stage1.model.obs_encoder, stage1.model.transformer
            self._build_head(
                dict(stage1.hparams["data_spec"]), int(self.transformer.norm.normalized_shape[0])
            )
            if freeze_encoder:
                for p in [*self.obs_encoder.parameters(), *self.transformer.parameters()]:
                    p.requires_grad_(False)
        elif data_spec is not None:
            self._build_scratch(data_spec)

    method_name = property(
        lambda self: "bc_scratch" if self.hparams.pretrained is None
        else ("bc_pretrained_frozen" if self.hparams.freeze_encoder else "bc_pretrained")
    )  # fmt: skip

    def _build_scratch(self, spec: dict[str, Any]) -> None:
        h = self.hparams
        self.obs_encoder = ObservationEncoder(
            spec["obs_shapes"], spec["task_emb_dim"], h.latent_dim, h.encoders
        )
        self.transformer = TemporalTransformer(h.latent_dim, spec["history"], self.obs_encoder.num_modalities,
                                               h.depth, h.heads, h.dropout)  # fmt: skip
        self._build_head(spec, h.latent_dim)

    def _build_head(self, spec: dict[str, Any], latent_dim: int) -> None:
        # The head sees z_t only; a zero "code" keeps the stage-I decoder classes reusable.
        self.code_dim = 1
        if self.hparams.decoder == "gmm":
            self.head = GMMDecoder(latent_dim, self.code_dim, spec["action_dim"], self.hparams.gmm_modes)
        else:
            self.head = DeterministicDecoder(latent_dim, self.code_dim, spec["action_dim"])
        self.hparams["data_spec"] = spec

    def setup(self, stage: str) -> None:
        if self.head is None:
            dm = self.trainer.datamodule
            dm.setup(stage)
            self._build_scratch(data_spec_of(dm))

    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Per-step modality tokens ``(N, L, M, D)`` of observations ``obs[key]: (N, L, ...)``."""
        assert self.obs_encoder is not None
        return self.obs_encoder(obs, task_emb)

    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """``z_t`` ``(N, D)`` of a ``T``-step token window."""
        assert self.transformer is not None
        return self.transformer.latest(tokens)

    def latent(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        return self.latent_from_tokens(self.step_tokens(obs, task_emb))

    def act_from_latent(self, z: torch.Tensor) -> torch.Tensor:
        assert self.head is not None
        return self.head.act(z, z.new_zeros(*z.shape[:-1], self.code_dim))

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        assert self.head is not None
        history = self.hparams.data_spec["history"]
        obs = {k: v[:, :history] for k, v in batch["obs"].items()}  # o_{t-T+1} .. o_t
        z = self.latent(obs, batch.get("task_emb"))
        loss_act = masked_mean(self.head.loss(z, z.new_zeros(z.shape[0], self.code_dim), batch["actions"][:, 0]),
                               batch["valid"][:, 0])  # fmt: skip
        self.log(
            f"{split}/loss_act", loss_act, batch_size=z.shape[0], prog_bar=True, sync_dist=split == "val"
        )
        return loss_act

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self.head is None and checkpoint.get("hyper_parameters", {}).get("data_spec"):
            self._build_scratch(checkpoint["hyper_parameters"]["data_spec"])
