"""`PrisePretraining`: stage I of PRISE, action quantization, as a LightningModule.

L = loss_dyn + beta * loss_act_decode + loss_vq (Zheng et al., 2024, Eq. 4), on windows of T
history steps and K dynamics steps. Stage II (BPE) runs after fit as the `SkillTokenization`
callback and stores the vocabulary in this module's checkpoint.
"""

from __future__ import annotations

import inspect
from typing import Any

import torch

from prise.lit.base import PriseLightningModule
from prise.nn.observation_encoder import EncoderKind
from prise.nn.prise_model import DecoderKind, PriseModel

VOCAB_KEY = "skill_vocabulary"


class PrisePretraining(PriseLightningModule):
    """Stage-I PRISE: state encoder, action quantizer, latent dynamics and action decoder.

    The observation keys, action width, task-embedding width, T and K come from the datamodule
    at setup (``data_spec``) and are saved with the hyperparameters, so a checkpoint rebuilds the
    network on its own.

    Args:
        encoders: per observation key, ``drq`` (84x84 frames), ``resnet_film`` (LIBERO 128x128
            cameras, FiLM on the task) or ``mlp`` (low-dim); unnamed keys get a default by shape.
        latent_dim: width of tokens and latent states.
        depth: temporal transformer layers (paper: 4).
        heads: attention heads (paper: 8).
        dropout: transformer dropout.
        num_codes: ``C``, codebook size (paper: 10).
        code_dim: width of a code vector.
        vq_beta: VQ commitment weight.
        restart_dead_codes: re-seed codes that fall out of use.
        decoder: ``deterministic`` (L1; scripted MetaWorld) or ``gmm`` (NLL; human LIBERO demos).
        gmm_modes: mixture components of the GMM decoder (paper: 5).
        beta: weight of ``loss_act_decode`` (paper: 1 for MetaWorld, 0.01 for LIBERO).
        lr: Adam learning rate (paper: 1e-4).
        weight_decay: Adam weight decay.
        data_spec: filled in from the datamodule; leave unset.
    """

    method_name = "pretrain"  # run names: pretrain-<suite>-<tasks>-s<seed>

    def __init__(
        self,
        encoders: dict[str, EncoderKind] | None = None,
        latent_dim: int = 256,
        depth: int = 4,
        heads: int = 8,
        dropout: float = 0.1,
        num_codes: int = 10,
        code_dim: int = 64,
        vq_beta: float = 0.25,
        restart_dead_codes: bool = True,
        decoder: DecoderKind = "deterministic",
        gmm_modes: int = 5,
        beta: float = 1.0,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.model: PriseModel | None = None
        self.skill_vocabulary: dict[str, Any] | None = None
        if data_spec is not None:
            self._build(data_spec)

    def _build(self, spec: dict[str, Any]) -> None:
        # The network's own options carry the same names as this module's hyperparameters.
        options = {k: self.hparams[k] for k in inspect.signature(PriseModel).parameters if k in self.hparams}
        self.model = PriseModel(
            obs_shapes=spec["obs_shapes"],
            action_dim=spec["action_dim"],
            task_emb_dim=spec["task_emb_dim"],
            history=spec["history"],
            **options,
        )
        self.hparams["data_spec"] = spec

    def setup(self, stage: str) -> None:
        if self.model is not None:
            return
        dm = self.trainer.datamodule
        if dm is None:
            raise ValueError("PrisePretraining needs a datamodule (or data_spec) to know its inputs")
        dm.setup(stage)
        self._build(data_spec_of(dm))

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        assert self.model is not None
        out = self.model.pretrain_losses(batch)
        # Eq. 4: L = L_dyn + beta * L_act_decode (+ the VQ codebook/commitment loss)
        loss = out["loss_dyn"] + self.hparams.beta * out["loss_act_decode"] + out["loss_vq"]
        bs = batch["actions"].shape[0]
        for name in ("loss_dyn", "loss_act_decode", "loss_vq"):
            self.log(f"{split}/{name}", out[name], batch_size=bs, sync_dist=split == "val")
        self.log(f"{split}/loss", loss, batch_size=bs, prog_bar=True, sync_dist=split == "val")
        self.log(
            f"{split}/perplexity",
            self.model.quantizer.perplexity(out["codes"]),
            batch_size=bs,
            sync_dist=split == "val",
        )
        return loss

    def on_train_epoch_start(self) -> None:
        assert self.model is not None
        self.model.quantizer.reset_counts()

    def on_train_epoch_end(self) -> None:
        assert self.model is not None
        counts = self.model.quantizer.counts  # this epoch's assignments (summed over ranks)
        share = counts / counts.sum().clamp(min=1)
        self.log("train/codes_used", (counts > 0).sum().float())
        for k, s in enumerate(share.tolist()):
            self.log(f"code_usage/{k}", s)

    # The vocabulary travels inside the checkpoint: a stage-I checkpoint alone is enough for stage III.
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self.skill_vocabulary is not None:
            checkpoint[VOCAB_KEY] = self.skill_vocabulary

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self.skill_vocabulary = checkpoint.get(VOCAB_KEY)
        if self.model is None and checkpoint.get("hyper_parameters", {}).get("data_spec"):
            self._build(checkpoint["hyper_parameters"]["data_spec"])


def data_spec_of(dm: Any) -> dict[str, Any]:
    """What a model needs to know of its data, as plain types (saved in hyperparameters)."""
    return {
        "obs_shapes": {k: list(v) for k, v in dm.obs_shapes.items()},
        "action_dim": int(dm.action_dim),
        "task_emb_dim": int(dm.task_emb_dim),
        "history": int(dm.history),
        "future": int(dm.future),
        "tasks": list(dm.task_names),
    }


def load_stage1(path: str) -> PrisePretraining:
    """A finished stage-I module from its checkpoint alone (network, weights and vocabulary).

    Stage III builds this inside its own ``__init__``, which LightningCLI runs under a context
    that makes every ``save_hyperparameters()`` record the *outer* module's config; the context is
    cleared here so the stage-I module keeps its own hyperparameters.
    """
    from lightning.pytorch.core.mixins.hparams_mixin import _given_hyperparameters

    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=False)
    except FileNotFoundError as err:
        raise FileNotFoundError(
            f"stage-I checkpoint not found: {path} (run stage I first, or set `pretrained`)"
        ) from err
    hparams = {k: v for k, v in checkpoint.get("hyper_parameters", {}).items() if not k.startswith("_")}
    if not hparams.get("data_spec"):
        raise ValueError(f"{path}: not a PrisePretraining checkpoint (no data_spec in its hyperparameters)")
    token = _given_hyperparameters.set(None)
    try:
        module = PrisePretraining(**hparams)
    finally:
        _given_hyperparameters.reset(token)
    module.on_load_checkpoint(checkpoint)
    module.load_state_dict(checkpoint["state_dict"])
    return module
