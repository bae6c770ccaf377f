"""`SkillPolicy`: PRISE stage III, a policy over skill tokens on top of a stage-I checkpoint.

Every training step t is relabeled with its target token (the longest vocabulary token that is a
prefix of the step's code sequence, by default), and a token head pi(sg(z_t)) is trained:

- multitask: ``loss_ce`` only (Zheng et al., 2024, Eq. 5);
- few-shot: ``loss_ce + loss_ft_decoder`` (Eq. 6), where ``loss_ft_decoder`` is the decoder's
  action loss over the first min(K, L_xi) codes of each candidate token xi, in expectation under
  pi (so its gradient reaches pi), with the decoder psi fine-tuned.

The state encoder (and the codebook) stay frozen in both modes. Relabeling runs once per run on
the training device (`DemoLatents`); without augmentation the same pass caches every step's
``z_t`` and training then reads latents instead of observation windows, and the decoder term
decodes each code once per step instead of each token (`per_code_decoder_loss`): the same loss
at a fraction of the cost.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from prise.actions.prise.skill_tokenizer import RelabelMode, SkillTokenizer
from prise.actions.prise.stage1_record import Stage1CheckpointError, check_data, stage1_model
from prise.nn.token_head import TokenHead
from prise.policies.prise.agent import SkillAgent
from prise.policies.prise.demo_latents import DemoLatents
from prise.policies.prise.token_decoder_loss import per_code_decoder_loss
from prise.training.module import PriseLightningModule


class SkillPolicy(PriseLightningModule):
    """A skill-token policy with a frozen PRISE encoder and (few-shot) a fine-tuned action decoder.

    Args:
        pretrained: path of a stage-I checkpoint (``checkpoints/prise_stage1.ckpt``): encoders,
            quantizer, decoder and skill vocabulary (read once; see ``stage1``).
        mode: ``multitask`` (cross-entropy only) or ``fewshot`` (plus the decoder fine-tuning loss).
        vocabulary: ``bpe`` (the checkpoint's skill tokens) or ``codes`` (PRISE without BPE: the C codes).
        relabel: ``greedy`` (longest vocabulary prefix; the paper) or ``bpe_first`` (the reference code).
        horizon: ``K``, how many of a token's codes the few-shot decoder loss covers (at most the
            datamodule's ``future + 1``).
        ft_weight: weight of ``loss_ft_decoder`` (the authors' ``alpha``: 1).
        decoder_weight: weight of each step's decoder loss inside ``loss_ft_decoder``. Default: 1
            for the L1 decoder; the stage-I ``beta`` (0.01) for the GMM decoder, as the authors'
            code keeps the GMM's loss coefficient when fine-tuning (its NLL can be negative, and
            unscaled it would pull pi toward long tokens).
        cache_latents: train on cached ``z_t`` instead of re-encoding windows (exact with a frozen
            encoder and unaugmented inputs). Default: on when the datamodule does not augment.
        hidden_dim: width of the token head.
        layers: depth of the token head.
        lr: Adam learning rate of the token head (and of the decoder in few-shot mode).
        weight_decay: Adam weight decay.
        data_spec: what the data looks like; `prise` links it from the datamodule and it must
            match the stage-I data.
        stage1: filled in from ``pretrained`` (network, data spec, vocabulary) and saved, so this
            module's checkpoints rebuild without the stage-I file; leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        mode: Literal["multitask", "fewshot"] = "fewshot",
        vocabulary: Literal["bpe", "codes"] = "bpe",
        relabel: RelabelMode = "greedy",
        horizon: int = 3,
        ft_weight: float = 1.0,
        decoder_weight: float | None = None,
        cache_latents: bool | None = None,
        hidden_dim: int = 256,
        layers: int = 3,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
        stage1: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        if mode not in ("multitask", "fewshot"):
            raise ValueError(f"mode must be 'multitask' or 'fewshot', got {mode!r}")
        self.save_hyperparameters()
        record, self.prise = stage1_model(pretrained, stage1)
        if vocabulary == "bpe" and record.get("vocabulary") is None:
            raise Stage1CheckpointError(
                f"{record['path']}: not a finished stage-I checkpoint (no skill vocabulary)"
            )
        self.hparams["stage1"] = record  # the checkpoint then rebuilds without the stage-I file
        if data_spec is not None:
            check_data(record, data_spec)
        if decoder_weight is None:
            gmm = self.prise.spec.decoder == "gmm"
            decoder_weight = float(record.get("beta", 1.0)) if gmm else 1.0
        self.decoder_weight = decoder_weight
        num_codes = self.prise.quantizer.num_codes
        self.tokenizer = (
            SkillTokenizer.from_dict(record["vocabulary"])
            if vocabulary == "bpe"
            else SkillTokenizer.codes_only(num_codes)
        )
        self.head = TokenHead(self.prise.spec.latent_dim, len(self.tokenizer), hidden_dim, layers)
        self.register_buffer(
            "codes_table", torch.as_tensor(self.tokenizer.codes_table(pad=0)), persistent=False
        )
        self.register_buffer("token_lengths", torch.as_tensor(self.tokenizer.token_lengths), persistent=False)
        # Frozen: the state encoder, the action encoder and the codebook. Few-shot fine-tunes psi.
        for p in self.prise.parameters():
            p.requires_grad_(False)
        if mode == "fewshot":
            for p in self.prise.decoder.parameters():
                p.requires_grad_(True)
        self.demos: DemoLatents | None = None  # per-step targets (and latents), built once per run
        self.future = 0  # K of the datamodule's windows (cached-latent batches are rebuilt to it)

    # --- relabeling (and latent caching), once per run, on the training device -----------------
    def setup(self, stage: str) -> None:
        super().setup(stage)
        dm = self.trainer.datamodule
        if dm is None:
            raise ValueError("SkillPolicy needs a DemoDataModule to relabel its demonstrations")
        dm.setup(stage)
        check_data(self.hparams.stage1, dm.data_spec)
        if self._caches(dm):
            dm.serve_step_indices()  # before the loaders are built: batches carry step indices only

    def _caches(self, dm: Any) -> bool:
        wanted = self.hparams.cache_latents
        if wanted and dm.augments:
            raise ValueError(
                "model.init_args.cache_latents=true needs unaugmented inputs: set "
                "data.init_args.shift_pad=0 and color_jitter=0 (or leave cache_latents unset)"
            )
        return not dm.augments if wanted is None else bool(wanted)

    # Lightning calls these after moving the module to its device and before building the loaders.
    def on_fit_start(self) -> None:
        self._prepare_demos()

    def on_validation_start(self) -> None:
        self._prepare_demos()

    def _prepare_demos(self) -> None:
        if self.demos is None:
            trainer = self.trainer
            self.relabel_demos(
                trainer.datamodule, self._caches(trainer.datamodule), trainer.global_rank, trainer.world_size
            )

    @torch.no_grad()
    def relabel_demos(self, dm: Any, cache_latents: bool = False, rank: int = 0, world: int = 1) -> None:
        """Encode every demo (train and val) once on this module's device, label each step with its
        target token, and with ``cache_latents`` keep every step's ``z_t`` for training."""
        readers = dm.readers
        self.future = int(dm.future)
        was_training = self.prise.training
        self.demos = DemoLatents.build(
            self.prise, [dm.episodes("train"), dm.episodes("val")], len(readers),
            max(r.num_episodes for r in readers), self.tokenizer, self.hparams.relabel,
            self.device, cache_latents, rank, world,
        )  # fmt: skip
        self.prise.train(was_training)

    def target_tokens(self, batch: dict[str, Any]) -> torch.Tensor:
        assert self.demos is not None, "relabel_demos has not run"
        self.demos = self.demos.to(self.device)
        return self.demos.targets[self.demos.flat(batch)]

    # --- losses -----------------------------------------------------------------------------
    def batch_latents(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``z (B, K+1, D)``, actions and valid of a batch: encoded from its observation windows,
        or gathered from the cached latents for step-index batches."""
        if "obs" in batch:
            with torch.no_grad():
                z = self.prise.window_latents(batch["obs"], batch.get("task_emb"))  # frozen G
            return z, batch["actions"], batch["valid"]
        assert self.demos is not None and self.demos.z is not None, "latents were not cached"
        return self.demos.window(self.demos.flat(batch), self.future)

    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        z, actions, valid = self.batch_latents(batch)
        logits = self.head(z[:, 0])
        target = self.target_tokens(batch)
        # loss_ce (Eq. 5): the token head predicts the relabeled skill token of step t.
        out = {"loss_ce": nn.functional.cross_entropy(logits, target)}
        out["accuracy"] = (logits.argmax(-1) == target).float().mean()
        if self.hparams.mode == "fewshot":
            out["loss_ft_decoder"] = self.ft_decoder_loss(z, logits, actions, valid)
        return out

    def ft_decoder_loss(
        self, z: torch.Tensor, logits: torch.Tensor, actions: torch.Tensor, valid: torch.Tensor
    ) -> torch.Tensor:
        """loss_ft_decoder (Eq. 6): E_{xi ~ pi}[ sum_{i < min(K, L_xi)} w * L_act(psi(sg(z_{t+i}), xi[i]), a_{t+i}) ].

        Every candidate token is decoded against the next steps' actions (each code once per step,
        then gathered per token); the per-token losses are averaged under pi's probabilities, so
        both pi and psi get gradients. ``w`` is ``decoder_weight``.
        """
        codebook = self.prise.quantizer.embed(torch.arange(self.prise.quantizer.num_codes, device=z.device))
        per_token = per_code_decoder_loss(
            self.prise.decoder.loss_per_code, codebook, z, actions, valid,
            self.codes_table, self.token_lengths, self.hparams.horizon,
        )  # fmt: skip
        per_token = per_token * self.decoder_weight
        return (torch.softmax(logits.float(), -1) * per_token).sum(-1).mean()

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        out = self.losses(batch)
        loss = out["loss_ce"] + self.hparams.ft_weight * out.get("loss_ft_decoder", 0.0)
        self.log_losses(split, {**out, "loss": loss}, batch["step"].shape[0])
        return loss

    def on_train_epoch_start(self) -> None:
        self.prise.eval()  # frozen parts stay in eval mode (no dropout, no code tracking)

    # --- acting (used by the rollout agent) ------------------------------------------------------
    def make_agent(self, task_emb: np.ndarray | None, max_open_loop: int | None = None) -> SkillAgent:
        """Plays tokens code by code, re-planning when a token is used up (or after ``max_open_loop``)."""
        return SkillAgent(self, task_emb, self.prise.history, max_open_loop, self.device)

    method_name = property(lambda self: "prise" if self.hparams.vocabulary == "bpe" else "prise_nobpe")

    @torch.no_grad()
    def step_tokens(self, obs: dict[str, torch.Tensor], task_emb: torch.Tensor | None) -> torch.Tensor:
        """Per-step modality tokens ``(N, L, M, D)`` of observations ``obs[key]: (N, L, ...)``."""
        return self.prise.obs_encoder(obs, task_emb)

    @torch.no_grad()
    def latent_from_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """``z_t`` ``(N, D)`` of a ``T``-step token window."""
        return self.prise.transformer.latest(tokens)

    @torch.no_grad()
    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor:
        """Greedy token choice ``argmax pi(z)`` for a batch of latents."""
        return self.head(z).argmax(-1)

    @torch.no_grad()
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """``a = psi(z, e_code)`` for a batch of latents and codes."""
        return self.prise.decoder.act(z, self.prise.quantizer.embed(codes))
