"""`PrisePretraining`: stage I of PRISE, action quantization, as a LightningModule.

L = loss_dyn + beta * loss_act_decode + loss_vq (Zheng et al., 2024, Eq. 4), on windows of T
history steps and K dynamics steps. Stage II (BPE) runs after fit as the `SkillTokenization`
callback (or later with `prise tokenize`) and stores the vocabulary in this module's checkpoint.
"""

from __future__ import annotations

from typing import Any

import torch

from prise.actions.prise.network import PAPER_NETWORK, LossForm, NetworkSpec, PriseModel
from prise.actions.prise.quantizer import codes_used, perplexity
from prise.core.config_error import ConfigError
from prise.training.module import PriseLightningModule, require_data_spec

VOCAB_KEY = "skill_vocabulary"


def build_prise_model(network: NetworkSpec | dict[str, Any], data_spec: dict[str, Any]) -> PriseModel:
    """The stage-I network for data described by ``data_spec`` (see `DemoDataModule.data_spec`)."""
    return PriseModel(
        obs_shapes=data_spec["obs_shapes"],
        action_dim=data_spec["action_dim"],
        task_emb_dim=data_spec["task_emb_dim"],
        history=data_spec["history"],
        spec=NetworkSpec.of(network),
    )


class PrisePretraining(PriseLightningModule):
    """Stage-I PRISE: state encoder, action quantizer, latent dynamics and action decoder.

    Args:
        network: sizes and kinds of the network (paper defaults; see `NetworkSpec`).
        beta: weight of ``loss_act_decode`` (paper: 1 for MetaWorld, 0.01 for LIBERO).
        loss_form: how Eq. 4's terms are reduced over steps and action dimensions, which the paper
            does not say: ``authors`` (default), as the authors' code (``2 - 2 cos`` and the VQ
            loss summed over the K steps, the L1 averaged over action dimensions and summed over
            K steps: about 6 times less weight on actions than ``mean`` with K = 3 and 4-d
            actions); ``mean``, this project's earlier form (means over steps, L1 summed over
            dimensions). `PriseModel.pretrain_losses` has the details.
        dynamics: train with ``loss_dyn``; ``false`` is the paper's ablation without forward
            dynamics (codes then learn from action reconstruction alone; compare zeta). Under DDP
            it leaves the dynamics heads unused: add --trainer.strategy=ddp_find_unused_parameters_true.
        lr: Adam learning rate (paper: 1e-4).
        weight_decay: Adam weight decay.
        data_spec: what the data looks like; `prise` links it from the datamodule
            (in code: ``datamodule.data_spec``).
    """

    method_name = "pretrain"  # run names: pretrain-<suite>-<tasks>-s<seed>

    def __init__(
        self,
        network: NetworkSpec = PAPER_NETWORK,
        beta: float = 1.0,
        loss_form: LossForm = "authors",
        dynamics: bool = True,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        spec = NetworkSpec.of(network)
        data_spec = require_data_spec(data_spec, "PrisePretraining")
        if dynamics and int(data_spec.get("future", 1)) < 1:
            raise ConfigError(
                "data.init_args.future=0 with model.init_args.dynamics=true: loss_dyn (Eq. 2) has no "
                "future step to predict and stays 0; set future >= 1 (the paper's K = 3), or "
                "dynamics=false for the ablation without forward dynamics"
            )
        self.save_hyperparameters()
        self.hparams["network"] = spec.to_dict()  # plain types in checkpoints
        self.model = build_prise_model(spec, data_spec)
        self.skill_vocabulary: dict[str, Any] | None = None

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        out = self.model.pretrain_losses(batch, self.hparams.dynamics, self.hparams.loss_form)
        # Eq. 4: L = L_dyn + beta * L_act_decode (+ the VQ codebook/commitment loss)
        loss = out["loss_dyn"] + self.hparams.beta * out["loss_act_decode"] + out["loss_vq"]
        bs = batch["actions"].shape[0]
        quantizer = self.model.quantizer
        counts = quantizer.code_counts(out["codes"])
        if split == "train":
            self._track_codes(counts, out["queries"])
        values = {name: out[name] for name in ("loss_dyn", "loss_act_decode", "loss_vq")}
        self.log_losses(split, {**values, "loss": loss, "perplexity": perplexity(counts)}, bs)
        return loss

    @torch.no_grad()
    def _track_codes(self, counts: torch.Tensor, queries: torch.Tensor) -> None:
        """Code usage summed over every process; dead codes re-seeded with rank 0's queries."""
        quantizer = self.model.quantizer
        counts = self.trainer.strategy.reduce(counts, reduce_op="sum")
        dead = quantizer.record_usage(counts)
        if dead.numel() and queries.numel():
            pick = torch.randint(0, queries.shape[0], (dead.numel(),), device=queries.device)
            vectors = self.trainer.strategy.broadcast(queries[pick], src=0)  # every rank restarts alike
            quantizer.restart_codes(dead, vectors.to(queries.device))

    def on_train_epoch_start(self) -> None:
        self.model.quantizer.reset_counts()

    def on_train_epoch_end(self) -> None:
        counts = self.model.quantizer.counts  # this epoch's assignments (summed over ranks)
        share = counts / counts.sum().clamp(min=1)
        self.log("train/codes_used", float(codes_used(counts)))
        for k, s in enumerate(share.tolist()):
            self.log(f"code_usage/{k}", s)

    # The vocabulary travels inside the checkpoint: a stage-I checkpoint alone is enough for stage III.
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_save_checkpoint(checkpoint)
        if self.skill_vocabulary is not None:
            checkpoint[VOCAB_KEY] = self.skill_vocabulary

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_load_checkpoint(checkpoint)
        self.skill_vocabulary = checkpoint.get(VOCAB_KEY)
