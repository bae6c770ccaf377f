"""`SkillPolicy`: PRISE stage III, a policy over skill tokens on top of a stage-I checkpoint.

Every training step t is relabeled with its target token (the longest vocabulary token that is a
prefix of the step's code sequence, by default), and a token head pi(sg(z_t)) is trained:

- multitask: ``loss_ce`` only (Zheng et al., 2024, Eq. 5);
- few-shot: ``loss_ce + loss_ft_decoder`` (Eq. 6), where ``loss_ft_decoder`` is the decoder's
  action loss over the first min(K, L_xi) codes of each candidate token xi, in expectation under
  pi (so its gradient reaches pi), with the decoder psi fine-tuned.

The state encoder and the representation stay frozen in both modes, but for what the
representation fine-tunes in few-shot mode (PRISE: the decoder psi). The representation is
PRISE's VQ codes and BPE tokens by default; any `ActionRepresentation` plugs in by name
(``representation``), trained and rolled out by this same module. Relabeling runs once per run on
the training device (`DemoLatents`); without augmentation the same pass caches every step's
``z_t`` and training then reads latents instead of observation windows, and the decoder term
decodes each code once per step instead of each token (`per_code_decoder_loss`): the same loss
at a fraction of the cost.
"""

from __future__ import annotations

import copy
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from prise.actions.episode_codes import encode_episodes
from prise.actions.prise.stage1_record import check_data, stage1_model
from prise.actions.registry import representation_class
from prise.actions.representation import ActionRepresentation
from prise.actions.skill_tokenizer import RelabelMode, SkillTokenizer
from prise.core.config_error import ConfigError
from prise.core.phase_clock import RUN_CLOCK
from prise.nn.state_encoder import StateEncoder
from prise.nn.token_head import TokenHead
from prise.policies.frozen_encoder import FrozenEncoderActing, caches_latents
from prise.policies.pretraining_demos import pretraining_episodes
from prise.policies.prise.agent import SkillAgent
from prise.policies.prise.demo_latents import DemoLatents
from prise.policies.prise.token_decoder_loss import per_code_decoder_loss
from prise.training.module import PriseLightningModule


class SkillPolicy(FrozenEncoderActing, PriseLightningModule):
    """A skill-token policy with a frozen PRISE encoder and (few-shot) a fine-tuned action decoder.

    Args:
        pretrained: path of a stage-I checkpoint (``checkpoints/prise_stage1.ckpt``): encoders,
            quantizer, decoder and skill vocabulary (read once; see ``stage1``).
        mode: ``multitask`` (cross-entropy only) or ``fewshot`` (plus the decoder fine-tuning loss).
        vocabulary: ``bpe`` (the checkpoint's skill tokens) or ``codes`` (PRISE without BPE: the C codes).
        representation: the action representation, by name (`prise.actions.registry`: ``prise``)
            or the class path of an `ActionRepresentation`; one that learns from data is fitted
            on the stage-I checkpoint's pretraining demos.
        relabel: ``greedy`` (longest vocabulary prefix; the paper) or ``bpe_first`` (the reference code).
        token_set: the tokens pi chooses among, in ``loss_ce``, Eq. 6's expectation and the
            rollout argmax: ``targets``, those that occur among the relabeled targets of the
            training demos (the authors' ``train_prise.py`` sizes pi's output layer so; with 5
            demos a few dozen of |V|), or ``vocabulary``, all |V| (this project's earlier choice,
            which let pi drift to single codes the demos never label).
        horizon: ``K``, how many of a token's codes the few-shot decoder loss covers (at most the
            datamodule's ``future + 1``).
        ft_weight: weight of ``loss_ft_decoder`` (the authors' ``alpha``: 1).
        decoder_weight: weight of each step's decoder loss inside ``loss_ft_decoder``. Default: 1
            for the L1 decoder; the stage-I ``beta`` (0.01) for the GMM decoder, as the authors'
            code keeps the GMM's loss coefficient when fine-tuning (its NLL can be negative, and
            unscaled it would pull pi toward long tokens).
        cache_latents: train on cached ``z_t`` instead of re-encoding windows (exact with a frozen
            encoder and unaugmented inputs). Default: on when the datamodule does not augment.
        hidden_dim: width of the token head (the authors' ``hidden_dim``, 1024; the CPU configs
            set 256).
        layers: depth of the token head.
        lr: Adam learning rate of the token head (and of the decoder in few-shot mode).
        weight_decay: Adam weight decay.
        data_spec: what the data looks like; `prise` links it from the datamodule and it must
            match the stage-I data.
        stage1: filled in from ``pretrained`` (network, data spec, vocabulary) and saved, so this
            module's checkpoints rebuild without the stage-I file; leave unset.
        representation_state: filled in with the fitted representation's state (``state()``) and
            saved with ``stage1``; leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        mode: Literal["multitask", "fewshot"] = "fewshot",
        vocabulary: Literal["bpe", "codes"] = "bpe",
        relabel: RelabelMode = "greedy",
        token_set: Literal["targets", "vocabulary"] = "targets",
        horizon: int = 3,
        ft_weight: float = 1.0,
        decoder_weight: float | None = None,
        cache_latents: bool | None = None,
        hidden_dim: int = 1024,
        layers: int = 3,
        lr: float = 1e-4,
        weight_decay: float = 0.0,
        data_spec: dict[str, Any] | None = None,
        stage1: dict[str, Any] | None = None,
        representation: str = "prise",
        representation_state: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        if mode not in ("multitask", "fewshot"):
            raise ValueError(f"mode must be 'multitask' or 'fewshot', got {mode!r}")
        if token_set not in ("targets", "vocabulary"):
            raise ConfigError(f"model.init_args.token_set={token_set!r}: expected 'targets' or 'vocabulary'")
        self.save_hyperparameters()
        record, stage1_network = stage1_model(pretrained, stage1)
        self.hparams["stage1"] = record  # the checkpoint then rebuilds without the stage-I file
        if data_spec is not None:
            check_data(record, data_spec)
        # G and the representation: the stage-I network's parts (its dynamics heads stay behind)
        self.encoder = StateEncoder(
            stage1_network.obs_encoder, stage1_network.transformer, stage1_network.history
        )
        cls = representation_class(representation)
        self.actions: ActionRepresentation = cls.build(
            stage1_network, record, vocabulary, representation_state
        )
        if self.actions.needs_fit:
            self.actions.fit(pretraining_episodes(record))
        self.hparams["representation_state"] = self.actions.state()
        if decoder_weight is None:
            gmm = stage1_network.spec.decoder == "gmm"
            decoder_weight = float(record.get("beta", 1.0)) if gmm else 1.0
        self.decoder_weight = decoder_weight
        tokens = self.actions.vocabulary
        self.head = TokenHead(self.encoder.latent_dim, len(tokens), hidden_dim, layers)
        self.register_buffer("codes_table", torch.as_tensor(tokens.codes_table(pad=0)), persistent=False)
        self.register_buffer("token_lengths", torch.as_tensor(tokens.token_lengths), persistent=False)
        # which tokens pi may choose (`token_set`); set by relabeling, kept in checkpoints
        self.register_buffer("allowed_tokens", torch.ones(len(tokens), dtype=torch.bool))
        # Frozen: the state encoder and the representation, but what few-shot fine-tunes (psi).
        for p in [*self.encoder.parameters(), *self.actions.parameters()]:
            p.requires_grad_(False)
        if mode == "fewshot":
            for p in self.actions.finetuned_parameters():
                p.requires_grad_(True)
        self.representation_metrics: dict[str, Any] = {}  # measured at fit start, into results.json
        # the representation as stage I left it, which that measurement reads: a run resumed from
        # a checkpoint starts fit with psi already fine-tuned (a list keeps it out of the module
        # tree: not saved, trained or counted)
        self._as_stage1: list[ActionRepresentation] = [copy.deepcopy(self.actions)]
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
        return caches_latents(self.hparams.cache_latents, dm)

    # Lightning calls these after moving the module to its device and before building the loaders.
    def on_fit_start(self) -> None:
        self._prepare_demos()
        self.representation_metrics = self.measure_representation(self.trainer.datamodule.episodes("train"))

    @torch.no_grad()
    def measure_representation(self, episodes: Any) -> dict[str, Any]:
        """Compression and reconstruction on demos stage I and II never saw: each demo's step
        codes tokenized left to right (tokens per action step, as a rollout would play them), and
        every step's action decoded from its own code on its own latent (the L1 per action dimension),
        as the chunk representations are measured (`ChunkTokenPolicy.measure_representation`).
        The decoder is stage I's psi, before few-shot fine-tunes it, also in a resumed run."""
        tokens, steps, error, width = 0, 0, 0.0, 1
        stage1 = self._as_stage1[0].to(self.device)
        for ep, codes, z in encode_episodes(self.encoder, stage1, episodes, self.device, "measuring", True):
            assert z is not None
            decoded = stage1.decode(
                torch.as_tensor(z, device=self.device), torch.as_tensor(codes, device=self.device)
            )
            actions = ep["actions"].to(self.device).float()
            tokens += len(self.tokenizer.encode(codes))
            steps, width = steps + len(codes), actions.shape[-1]
            error += float((decoded.float() - actions).abs().sum())
        return {
            "tokens_per_step": tokens / max(steps, 1),
            "reconstruction_l1": error / max(steps * width, 1),
            "steps": steps,
        }

    def on_validation_start(self) -> None:
        self._prepare_demos()

    def _prepare_demos(self) -> None:
        if self.demos is None:
            trainer = self.trainer
            with RUN_CLOCK.measure("data/relabel"):
                self.relabel_demos(
                    trainer.datamodule,
                    self._caches(trainer.datamodule),
                    trainer.global_rank,
                    trainer.world_size,
                )

    @torch.no_grad()
    def relabel_demos(self, dm: Any, cache_latents: bool = False, rank: int = 0, world: int = 1) -> None:
        """Encode every demo (train and val) once on this module's device, label each step with its
        target token, and with ``cache_latents`` keep every step's ``z_t`` for training."""
        readers = dm.readers
        self.future = int(dm.future)
        self.demos = DemoLatents.build(
            self.encoder,
            self.actions,
            [dm.episodes("train"), dm.episodes("val")],
            len(readers),
            max(r.num_episodes for r in readers),
            self.tokenizer,
            self.hparams.relabel,
            self.device,
            cache_latents,
            rank,
            world,
        )
        if self.hparams.token_set == "targets":
            seen = torch.bincount(self.demos.targets, minlength=len(self.tokenizer)) > 0
            self.allowed_tokens.copy_(seen.to(self.allowed_tokens.device))

    def token_logits(self, z: torch.Tensor) -> torch.Tensor:
        """pi's logits over the vocabulary, ``-inf`` for the tokens it may not choose (`token_set`):
        the softmax of ``loss_ce`` and Eq. 6 then runs over the allowed tokens only."""
        logits = self.head(z).float()
        return logits.masked_fill(~self.allowed_tokens, float("-inf"))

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
                z = self.encoder.window_latents(batch["obs"], batch.get("task_emb"))  # frozen G
            return z, batch["actions"], batch["valid"]
        assert self.demos is not None and self.demos.z is not None, "latents were not cached"
        return self.demos.window(self.demos.flat(batch), self.future)

    def losses(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        z, actions, valid = self.batch_latents(batch)
        logits = self.token_logits(z[:, 0])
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
        """loss_ft_decoder (Eq. 6):
        E_{xi ~ pi}[ sum_{i < min(K, L_xi)} w * L_act(psi(sg(z_{t+i}), xi[i]), a_{t+i}) ].

        Every candidate token is decoded against the next steps' actions (each code once per step,
        then gathered per token); the per-token losses are averaged under pi's probabilities, so
        both pi and psi get gradients. ``w`` is ``decoder_weight``.
        """
        per_token = per_code_decoder_loss(
            self.actions.code_losses,
            z,
            actions,
            valid,
            self.codes_table,
            self.token_lengths,
            self.hparams.horizon,
        )
        per_token = per_token * self.decoder_weight
        # masked tokens weigh 0; where= keeps 0 * (a huge loss) from becoming nan
        weights = torch.softmax(logits.float(), -1)
        return torch.where(weights > 0, weights * per_token, 0.0).sum(-1).mean()

    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        out = self.losses(batch)
        loss = out["loss_ce"] + self.hparams.ft_weight * out.get("loss_ft_decoder", 0.0)
        logged = {**out, "loss": loss}
        if split == "val":
            logged["first_action_l1"] = self.first_action_l1(batch)
        self.log_losses(split, logged, batch["step"].shape[0])
        return loss

    @torch.no_grad()
    def first_action_l1(self, batch: dict[str, Any]) -> torch.Tensor:
        """L1 (mean over action dimensions) of the action a rollout would play at step t against
        a_t: psi(z_t, first code of argmax pi(z_t)). The same number as BC's and ACT's, so the
        few-shot budget can be chosen on validation demos for all of them (docs/results_budgets.md)."""
        z, actions, _ = self.batch_latents(batch)
        first_code = self.codes_table[self.pick_tokens(z[:, 0]), 0]
        played = self.decode(z[:, 0], first_code)
        return (played.float() - actions[:, 0].float()).abs().mean()

    def on_train_epoch_start(self) -> None:
        self.encoder.eval()  # frozen parts stay in eval mode (no dropout, no code tracking)
        self.actions.eval()

    # --- acting (used by the rollout agent) ------------------------------------------------------
    def make_agent(  # type: ignore[override]
        self, task_emb: np.ndarray | None, max_open_loop: int | None = None
    ) -> SkillAgent:
        """Plays tokens code by code, re-planning when a token is used up (or after ``max_open_loop``)."""
        return SkillAgent(self, task_emb, self.encoder.history, max_open_loop, self.device)

    @property
    def tokenizer(self) -> SkillTokenizer:
        """The vocabulary pi chooses from (the representation's)."""
        return self.actions.vocabulary

    @property
    def method_name(self) -> str:  # type: ignore[override]
        if self.hparams.representation != "prise":
            return self.actions.name
        return "prise" if self.hparams.vocabulary == "bpe" else "prise_nobpe"

    # --- checkpoints of the earlier layout: one `prise` stage-I network, dynamics heads included
    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_load_checkpoint(checkpoint)
        state = checkpoint.get("state_dict", {})
        if state and "allowed_tokens" not in state:  # saved before `token_set`: pi chose among all |V|
            state["allowed_tokens"] = torch.ones_like(self.allowed_tokens)
        if any(k.startswith("prise.") for k in state):
            checkpoint["state_dict"] = {
                new: v for k, v in state.items() if (new := _current_key(k)) is not None
            }

    @torch.no_grad()
    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor:
        """Greedy token choice ``argmax pi(z)`` among the allowed tokens, for a batch of latents."""
        return self.token_logits(z).argmax(-1)

    @torch.no_grad()
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """``a = psi(z, e_code)`` for a batch of latents and codes (the representation's decoder)."""
        return self.actions.decode(z, codes)


# state_dict prefixes of the earlier layout (one `prise` module) -> today's (encoder + representation)
_MOVED_KEYS = {
    "prise.obs_encoder.": "encoder.obs_encoder.",
    "prise.transformer.": "encoder.transformer.",
    "prise.action_encoder.": "actions.action_encoder.",
    "prise.quantizer.": "actions.quantizer.",
    "prise.decoder.": "actions.decoder.",
}


def _current_key(key: str) -> str | None:
    """Today's name of a state_dict key (``None``: the stage-I dynamics heads, no longer kept)."""
    for old, new in _MOVED_KEYS.items():
        if key.startswith(old):
            return new + key.removeprefix(old)
    return None if key.startswith("prise.") else key
