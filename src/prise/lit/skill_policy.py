"""`SkillPolicy`: PRISE stage III, a policy over skill tokens on top of a stage-I checkpoint.

Every training step t is relabeled with its target token (the longest vocabulary token that is a
prefix of the step's code sequence, by default), and a token head pi(sg(z_t)) is trained:

- multitask: ``loss_ce`` only (Zheng et al., 2024, Eq. 5);
- few-shot: ``loss_ce + loss_ft_decoder`` (Eq. 6), where ``loss_ft_decoder`` is the decoder's
  action loss over the first min(K, L_xi) codes of each candidate token xi, in expectation under
  pi (so its gradient reaches pi), with the decoder psi fine-tuned.

The state encoder (and the codebook) stay frozen in both modes.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from prise.agents import SkillAgent
from prise.lit.base import PriseLightningModule
from prise.lit.episode_codes import encode_episodes
from prise.lit.stage1_record import Stage1CheckpointError, check_data, stage1_model
from prise.nn.token_head import TokenHead
from prise.tokenizer import RelabelMode, SkillTokenizer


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
        ft_weight: weight of ``loss_ft_decoder``.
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
        self.targets: torch.Tensor | None = None  # flat per-step target tokens
        self.offsets: torch.Tensor | None = None  # (tasks, episodes) -> start in `targets`

    # --- relabeling ----------------------------------------------------------------------------
    def setup(self, stage: str) -> None:
        super().setup(stage)
        dm = self.trainer.datamodule
        if dm is None:
            raise ValueError("SkillPolicy needs a DemoDataModule to relabel its demonstrations")
        dm.setup(stage)
        check_data(self.hparams.stage1, dm.data_spec)
        if self.targets is None:
            self.relabel_demos(dm)

    @torch.no_grad()
    def relabel_demos(self, dm: Any) -> None:
        """Encode every demo (train and val) into codes and label each step with its target token."""
        readers = dm.readers
        max_eps = max(r.num_episodes for r in readers)
        offsets = torch.full((len(readers), max_eps), -1, dtype=torch.long)
        refs, codes = [], []
        for split in ("train", "val"):
            for ep, ep_codes in encode_episodes(
                self.prise, dm.episodes(split), self.device, f"relabeling {split} demos"
            ):
                refs.append((int(ep["task_id"]), int(ep["episode"])))
                codes.append(ep_codes)
        chunks = self.tokenizer.relabel_many(codes, self.hparams.relabel)  # one pass over every demo
        start = 0
        for (task_id, episode), labels in zip(refs, chunks, strict=True):
            offsets[task_id, episode] = start
            start += len(labels)
        self.targets = torch.as_tensor(np.concatenate(chunks), dtype=torch.long, device=self.device)
        self.offsets = offsets.to(self.device)

    def target_tokens(self, batch: dict[str, Any]) -> torch.Tensor:
        assert self.targets is not None and self.offsets is not None
        self.targets, self.offsets = self.targets.to(self.device), self.offsets.to(self.device)
        return self.targets[self.offsets[batch["task_id"], batch["episode"]] + batch["step"]]

    # --- losses -----------------------------------------------------------------------------
    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        with torch.no_grad():
            z = self.prise.window_latents(batch["obs"], batch.get("task_emb"))  # (B, K+1, D), frozen G
        logits = self.head(z[:, 0])
        target = self.target_tokens(batch)
        # loss_ce (Eq. 5): the token head predicts the relabeled skill token of step t.
        out = {"loss_ce": nn.functional.cross_entropy(logits, target)}
        out["accuracy"] = (logits.argmax(-1) == target).float().mean()
        if self.hparams.mode == "fewshot":
            out["loss_ft_decoder"] = self.ft_decoder_loss(z, logits, batch["actions"], batch["valid"])
        return out

    def ft_decoder_loss(
        self, z: torch.Tensor, logits: torch.Tensor, actions: torch.Tensor, valid: torch.Tensor
    ) -> torch.Tensor:
        """loss_ft_decoder (Eq. 6): E_{xi ~ pi}[ sum_{i < min(K, L_xi)} L_act(psi(sg(z_{t+i}), xi[i]), a_{t+i}) ].

        Every candidate token is decoded against the next steps' actions; the per-token losses are
        averaged under pi's probabilities, so both pi and psi get gradients.
        """
        b, steps = valid.shape
        horizon = min(self.hparams.horizon, steps, self.codes_table.shape[1])  # no token is longer
        vocab = self.codes_table.shape[0]
        per_token = z.new_zeros(b, vocab)
        for i in range(horizon):
            e = self.prise.quantizer.embed(self.codes_table[:, i])  # (V, code_dim)
            zi = z[:, i, None].expand(b, vocab, z.shape[-1])
            ai = actions[:, i, None].expand(b, vocab, actions.shape[-1])
            step_loss = self.prise.decoder.loss(zi, e[None].expand(b, vocab, e.shape[-1]), ai)  # (B, V)
            mask = (self.token_lengths > i)[None] & valid[:, i, None]
            per_token = per_token + step_loss * mask
        return (torch.softmax(logits.float(), -1) * per_token).sum(-1).mean()

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        out = self.losses(batch)
        loss = out["loss_ce"] + self.hparams.ft_weight * out.get("loss_ft_decoder", 0.0)
        bs = batch["actions"].shape[0]
        for name, value in out.items():
            self.log(f"{split}/{name}", value, batch_size=bs, sync_dist=split == "val")
        self.log(f"{split}/loss", loss, batch_size=bs, prog_bar=True, sync_dist=split == "val")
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
