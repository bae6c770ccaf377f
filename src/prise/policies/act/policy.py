"""`ActPolicy`: ACT (Zhao et al., RSS 2023), the PRISE paper's strongest baseline, from scratch or on
PRISE's pretrained encoder ("ACT pretrained").

Each training window gives the observation history o_{t-T+1..t} and the next k actions
a_{t..t+k-1} (the datamodule's ``future`` must be at least k - 1); the loss is ACT's
``loss_act_chunk`` (L1 over the chunk, steps past the episode end masked) plus
``kl_weight * loss_kl`` (the CVAE's KL to N(0, I)). See `prise.policies.act.network` for the network and how
it differs from the paper's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from prise.actions.prise.stage1_record import baseline_encoder
from prise.nn.state_encoder import EncoderSpec
from prise.policies.act.agent import ChunkAgent
from prise.policies.act.network import ActNetwork, chunk_l1, kl_to_standard_normal
from prise.training.module import PriseLightningModule


class ActPolicy(PriseLightningModule):
    """ACT over our observation encoders, with temporal ensembling at rollout.

    Args:
        pretrained: a stage-I checkpoint whose state encoder gives the observation features
            (``None``: ACT from scratch, with its own encoders).
        freeze_encoder: keep a pretrained encoder (observation encoders and temporal transformer)
            fixed, as the paper's ACT pretrained does (default); ``false`` fine-tunes it with ACT
            (this project's earlier choice; its runs are named ``act_pretrained_finetuned``).
        network: the from-scratch encoder's sizes (a pretrained encoder keeps the stage-I sizes).
        chunk_size: ``k``, actions per query (the PRISE paper tuned it in {3, 5, 8, 10, 15}).
        hidden_dim: ACT's transformer width.
        style_dim: width of the CVAE's style variable.
        encoder_layers: layers of ACT's style and observation encoders.
        decoder_layers: layers of ACT's chunk decoder.
        heads: attention heads.
        dropout: ACT's transformer dropout.
        kl_weight: weight of ``loss_kl`` (ACT: 10).
        temporal_ensemble: ensemble overlapping chunks at rollout (ACT's default); ``false`` plays
            each chunk open loop.
        ensemble_coeff: ``m`` in ``w_i = exp(-m i)`` (ACT: 0.01).
        lr: AdamW learning rate.
        weight_decay: weight decay.
        data_spec: what the data looks like; `prise` links it from the datamodule.
        stage1: filled in from ``pretrained`` and saved (checkpoints stand alone); leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        freeze_encoder: bool = True,
        network: EncoderSpec = EncoderSpec(),  # noqa: B008 (frozen, never mutated)
        chunk_size: int = 10,
        hidden_dim: int = 256,
        style_dim: int = 32,
        encoder_layers: int = 4,
        decoder_layers: int = 1,
        heads: int = 8,
        dropout: float = 0.1,
        kl_weight: float = 10.0,
        temporal_ensemble: bool = True,
        ensemble_coeff: float = 0.01,
        lr: float = 1e-4,
        weight_decay: float = 1e-4,
        data_spec: dict[str, Any] | None = None,
        stage1: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        spec = EncoderSpec.of(network)
        self.save_hyperparameters()
        self.hparams["network"] = spec.to_dict()
        record, data_spec, self.obs_encoder, self.transformer = baseline_encoder(
            pretrained, stage1, freeze_encoder, spec, data_spec, "ActPolicy"
        )
        if record is not None:
            self.hparams["stage1"] = record
        if int(data_spec.get("future", chunk_size - 1)) + 1 < chunk_size:
            raise ValueError(
                f"chunk_size={chunk_size} needs windows of {chunk_size} actions: set "
                f"data.init_args.future={chunk_size - 1} (it is {data_spec['future']})"
            )
        self.hparams["data_spec"] = data_spec
        self.history = int(data_spec["history"])
        token_dim = self.obs_encoder.embed_dim
        self.act_net = ActNetwork(
            token_dim,
            int(data_spec["action_dim"]),
            chunk_size,
            self.obs_encoder.num_modalities + 1,
            hidden_dim,
            style_dim,
            encoder_layers,
            decoder_layers,
            heads,
            dropout,
        )

    @property
    def method_name(self) -> str:  # type: ignore[override]
        if self.hparams.stage1 is None:
            return "act"
        return "act_pretrained" if self.hparams.freeze_encoder else "act_pretrained_finetuned"

    # --- features ------------------------------------------------------------------------------
    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Per-step modality tokens ``(N, L, M, D)`` of observations ``obs[key]: (N, L, ...)``."""
        return self.obs_encoder(obs, task_emb)

    def memory(self, window: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """ACT's observation tokens ``(N, M + 1, D)`` (z_t, then step t's modality tokens) and z_t."""
        z = self.transformer.latest(window)
        return torch.cat([z[:, None], window[:, -1]], 1), z

    def chunk_from_tokens(self, window: torch.Tensor) -> torch.Tensor:
        """The test-time chunk ``(N, k, A)`` of a ``T``-step token window."""
        return self.act_net.act(self.memory(window)[0])

    def make_agent(self, task_emb: np.ndarray | None) -> ChunkAgent:  # type: ignore[override]
        """A query per step with temporal ensembling (or a chunk per query without it)."""
        h = self.hparams
        return ChunkAgent(
            self, task_emb, self.history, h.chunk_size, h.temporal_ensemble, h.ensemble_coeff, self.device
        )

    # --- losses -----------------------------------------------------------------------------
    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        obs = {k: v[:, : self.history] for k, v in batch["obs"].items()}  # o_{t-T+1} .. o_t
        memory, z = self.memory(self.step_tokens(obs, batch.get("task_emb")))
        k = self.hparams.chunk_size
        actions, valid = batch["actions"][:, :k], batch["valid"][:, :k]
        pred, mu, logvar = self.act_net(memory, z, actions.float(), valid)
        # ACT's loss: L1 over the chunk (masked past the episode end) + kl_weight * KL(q(s|.) || N(0, I))
        return {
            "loss_act_chunk": chunk_l1(pred, actions, valid),
            "loss_kl": kl_to_standard_normal(mu, logvar),
        }

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        out = self.losses(batch)
        loss = out["loss_act_chunk"] + self.hparams.kl_weight * out["loss_kl"]
        logged = {**out, "loss": loss}
        if split == "val":  # what the rollout sees: s = 0, any k
            logged["first_action_l1"] = self.first_action_l1(batch)
        self.log_losses(split, logged, batch["actions"].shape[0])
        return loss

    @torch.no_grad()
    def first_action_l1(self, batch: dict[str, Any]) -> torch.Tensor:
        """L1 (mean over action dimensions) of the test-time chunk's first action against a_t.

        Unlike ``loss_act_chunk`` it does not depend on k or on the style posterior, so it is the
        validation number to compare chunk sizes by (docs/results_budgets.md: ACT's chunk size k)."""
        obs = {k: v[:, : self.history] for k, v in batch["obs"].items()}
        first = self.chunk_from_tokens(self.step_tokens(obs, batch.get("task_emb")))[:, 0]
        return (first.float() - batch["actions"][:, 0].float()).abs().mean()

    def configure_optimizers(self) -> torch.optim.Optimizer:
        params = [p for p in self.parameters() if p.requires_grad]
        return torch.optim.AdamW(
            params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay, fused=True
        )
