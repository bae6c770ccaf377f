"""`ChunkTokenPolicy`: a policy over a chunk representation's tokens (FAST, per-dimension bins)
on the frozen stage-I encoder of the seed, so the action representation is the only difference
from PRISE's rows (issue 33).

Every training window's next H actions (a_t .. a_{t+H-1}; past the episode's end, its last
action repeated, as the representation was fitted) are encoded into a token sequence, and an
autoregressive decoder over ``z_t`` learns it teacher-forced: ``loss_ce_chunk``, the summed
cross-entropy of the sequence's tokens and its end. At rollout the decoder writes each chunk's
sequence greedily (or sampled), the representation decodes it, and the chunk plays open loop.
Unlike PRISE's decoder psi, the token decoder is not pretrained: it learns on the few-shot demos
alone (pi0-FAST pretrains its decoder on large data first; here it would be MT45, not built).

A learned representation (FSQ, residual VQ) also adapts its action decoder to the task, as PRISE's
few-shot stage fine-tunes psi (``loss_ft_decoder``, Eq. 6) and QueST's fine-tunes its decoder:
``loss_ft_decoder`` here is the L1 per action dimension of the demo chunk decoded from its own
tokens on ``z_t``, added with weight ``ft_weight`` and training only the representation's
`finetuned_parameters` (FSQ's decoder, RVQ's offset head). Where it differs from QueST: QueST
decodes tokens *sampled* from the prior's teacher-forced logits (`quest/algos/quest.py`,
`compute_prior_loss`), so its decoder also learns to absorb the prior's mistakes; ours decodes the
demo's own tokens, as PRISE's Eq. 6 term decodes the demo's codes, so no gradient passes through a
sample.
"""

from __future__ import annotations

import contextlib
import copy
import time
from typing import Any

import numpy as np
import torch

from prise.actions.chunk_representation import ChunkRepresentation
from prise.actions.learned_chunk_representation import LearnedChunkRepresentation
from prise.actions.prise.stage1_record import check_data, stage1_model
from prise.actions.registry import chunk_representation_class
from prise.core.config_error import ConfigError
from prise.core.phase_clock import RUN_CLOCK
from prise.nn.state_encoder import StateEncoder
from prise.nn.token_sequence_decoder import TokenSequenceDecoder
from prise.policies.chunk_tokens.agent import ChunkTokenAgent
from prise.policies.chunk_tokens.fit_cache import LatentInputsDigest, RepresentationFitCache, fit_key
from prise.policies.chunk_tokens.step_tables import ChunkStepTables, episode_chunks
from prise.policies.frozen_encoder import FrozenEncoderActing, caches_latents
from prise.policies.pretraining_demos import pretraining_episodes
from prise.training.module import PriseLightningModule

VALIDATION_EVERY = 10  # every 10th pretraining demo validates a learned representation's fit


def batch_chunks(actions: torch.Tensor, valid: torch.Tensor) -> np.ndarray:
    """A batch's chunks ``(B, H, A)`` with the steps past each episode's end (``valid`` False)
    holding its last valid action, as `episode_chunks` pads them."""
    a, v = actions.detach().cpu().double().numpy(), valid.detach().cpu().numpy().astype(bool)
    last = np.maximum(v.sum(1) - 1, 0)
    held = a[np.arange(len(a)), last][:, None]
    return np.where(v[..., None], a, held)


class ChunkTokenPolicy(FrozenEncoderActing, PriseLightningModule):
    """An autoregressive policy over chunk tokens; see the module docstring.

    Args:
        pretrained: path of the seed's stage-I checkpoint: its encoder G, frozen.
        representation: the chunk representation, by name (`prise.actions.registry`: ``fast``,
            ``bins``) or class path.
        horizon: ``H``, actions per chunk (the datamodule's ``future`` must be at least H - 1).
        representation_options: the representation's own arguments (FAST's ``scale``,
            ``vocab_size``; bins' ``bins``).
        replan_every: at rollout, play at most this many actions of a chunk before planning again
            (``None``: the whole chunk).
        sample: at rollout, sample tokens instead of the greedy argmax.
        width: the token decoder's width.
        depth: its layers.
        heads: its attention heads.
        dropout: its dropout.
        finetune_representation: fine-tune a learned representation's decoder on the task's demos
            (``loss_ft_decoder``; QueST's few-shot stage, VQ-BeT's offset head); ``False``: keep it
            as fitted on the pretraining demos. FAST and bins have no weights to tune.
        ft_weight: weight of ``loss_ft_decoder`` (QueST's ``l1_loss_scale``: 10; its cross-entropy
            averages over a chunk's tokens where ``loss_ce_chunk`` sums them).
        lr: Adam learning rate of the token decoder (and of the tuned representation weights).
        weight_decay: Adam weight decay.
        fit_stride: the pretraining chunks the representation is fitted on start every this many
            steps of each demo.
        cache_latents: compute every demo step's ``z_t`` and chunk tokens once and train from
            those tables (`ChunkStepTables`: same values, the decoder's work alone); ``None``:
            whenever the inputs are not augmented.
        fit_cache: keep the fitted representation in the cache (`RepresentationFitCache`) and
            reuse it when a run would fit the same one: the five tasks of a seed fit it once. A hit
            is what the fit would give, keyed by its inputs, initial weights and RNG state.
        data_spec: what the data looks like (linked from the datamodule; must match stage I).
        stage1: filled in from ``pretrained`` and saved; leave unset.
        representation_state: the fitted representation (`ChunkRepresentation.state`), saved so
            a checkpoint rebuilds it without refitting; leave unset.
    """

    def __init__(
        self,
        pretrained: str | None = None,
        representation: str = "fast",
        horizon: int = 10,
        representation_options: dict[str, Any] | None = None,
        replan_every: int | None = None,
        sample: bool = False,
        width: int = 128,
        depth: int = 2,
        heads: int = 4,
        dropout: float = 0.0,
        finetune_representation: bool = True,
        ft_weight: float = 10.0,
        lr: float = 3e-4,
        weight_decay: float = 0.0,
        fit_stride: int = 2,
        cache_latents: bool | None = None,
        fit_cache: bool = True,
        data_spec: dict[str, Any] | None = None,
        stage1: dict[str, Any] | None = None,
        representation_state: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        record, network = stage1_model(pretrained, stage1)
        self.hparams["stage1"] = record
        if data_spec is not None:
            check_data(record, data_spec)
        self.encoder = StateEncoder(network.obs_encoder, network.transformer, network.history)
        for p in self.encoder.parameters():
            p.requires_grad_(False)
        cls = chunk_representation_class(representation)
        given = {"action_dim": int(record["data_spec"]["action_dim"]), "horizon": horizon}
        if cls.conditioned:
            given["latent_dim"] = self.encoder.latent_dim
        self.actions: ChunkRepresentation = cls(
            **(representation_state or {**given, **(representation_options or {})})
        )
        if self.actions.horizon != horizon:
            raise ConfigError(f"representation_state is of H = {self.actions.horizon}, not horizon={horizon}")
        self.fit_seconds: float | None = None  # the representation's fit, None when it came fitted
        self.fit_cached = False  # the fit came from the cache (its seconds are the fit's that stored it)
        if not self.actions.fitted:
            self._fit_representation(record, fit_stride)
        for p in self.actions.parameters():  # fitted on the pretraining demos, then frozen
            p.requires_grad_(False)
        self.tunes_representation = bool(finetune_representation) and hasattr(
            self.actions, "finetuned_parameters"
        )
        if self.tunes_representation:  # but for the part its paper adapts to the task
            for p in self.actions.finetuned_parameters():
                p.requires_grad_(True)
        self.hparams["representation_state"] = self.actions.state()
        self.representation_metrics: dict[str, Any] = {}  # measured at fit start, into results.json
        # the representation as fitted, which that measurement reads: a run resumed from a
        # checkpoint starts fit with its decoder already fine-tuned (a list keeps it out of the
        # module tree: not saved, trained or counted)
        self._as_fitted: list[ChunkRepresentation] = [copy.deepcopy(self.actions)]
        self.tables: ChunkStepTables | None = None  # per-step z_t and targets (cache_latents)
        self.decoder = TokenSequenceDecoder(
            self.encoder.latent_dim,
            self.actions.vocab_size,
            self.actions.max_tokens,
            width,
            depth,
            heads,
            dropout,
        )

    @torch.no_grad()
    def _fit_representation(self, record: dict[str, Any], stride: int) -> None:
        """Fit on the stage-I checkpoint's pretraining demos: their chunks every ``stride`` steps
        (and, for a representation decoded on the state, the latents of the chunks' first steps),
        or take the same fit from the cache."""
        h = self.hparams.horizon
        self.encoder.eval()  # frozen: no dropout
        conditioned, caching = self.actions.conditioned, bool(self.hparams.fit_cache)
        # the key needs what the latents are computed from, not the latents: a hit encodes nothing
        inputs = LatentInputsDigest(self.encoder) if conditioned and caching else None

        def latent_of(ep: dict[str, Any]) -> torch.Tensor:  # z of the chunks' first steps
            return self.encoder.episode_latents(ep["obs"], ep.get("task_emb"))[::stride]

        chunk_list, latents = [], []
        for ep in pretraining_episodes(record):
            chunk_list.append(episode_chunks(ep["actions"], h, stride))
            if inputs is not None:
                inputs.add(ep)
            elif conditioned:  # no cache: encode in this one pass
                latents.append(latent_of(ep))
        chunks = np.concatenate(chunk_list)
        cache = None
        if caching:
            key = fit_key(self.actions, chunks, None if inputs is None else inputs.hexdigest())
            cache = RepresentationFitCache(key)
        with cache.lock() if cache is not None else contextlib.nullcontext():
            hit = cache.load() if cache is not None else None
            if hit is not None:
                self.actions = hit.rebuild(type(self.actions))
                self.fit_seconds, self.fit_cached = hit.fit_seconds, True
                return
            if inputs is not None:  # a miss: read the demos again to encode them, once per seed
                latents = [latent_of(ep) for ep in pretraining_episodes(record)]
            z = torch.cat(latents) if latents else None
            start = time.perf_counter()
            with RUN_CLOCK.measure("representation fit"), torch.enable_grad():
                if (
                    isinstance(self.actions, LearnedChunkRepresentation)
                    and len(chunk_list) >= VALIDATION_EVERY
                ):
                    # its training length is chosen on every 10th pretraining demo, held out
                    val = np.concatenate(
                        [np.full(len(c), i % VALIDATION_EVERY == 0) for i, c in enumerate(chunk_list)]
                    )
                    split = torch.as_tensor(val)
                    self.actions.fit(chunks[~val], z[~split], validation=(chunks[val], z[split]))
                else:
                    self.actions.fit(chunks, z)
            self.fit_seconds = time.perf_counter() - start
            if cache is not None:
                cache.store(self.actions, self.fit_seconds)

    @property
    def method_name(self) -> str:  # type: ignore[override]
        return self.actions.name

    @property
    def history(self) -> int:
        return self.encoder.history

    def setup(self, stage: str) -> None:
        super().setup(stage)
        dm = self.trainer.datamodule
        if dm is not None and int(getattr(dm, "future", 0)) + 1 < self.hparams.horizon:
            raise ConfigError(
                f"model.init_args.horizon={self.hparams.horizon} needs data.init_args.future >= "
                f"{self.hparams.horizon - 1} (it is {dm.future})"
            )
        if dm is not None and hasattr(dm, "serve_step_indices") and self._caches(dm):
            dm.serve_step_indices()  # before the loaders are built: batches carry step indices only

    def _caches(self, dm: Any) -> bool:
        return caches_latents(self.hparams.cache_latents, dm)

    def build_tables(self, dm: Any) -> None:
        """`ChunkStepTables` of the datamodule's train and val demos, on this module's device."""
        self.encoder.eval()
        with RUN_CLOCK.measure("data/relabel"):
            self.tables = ChunkStepTables.build(
                self.encoder,
                self.actions,
                [dm.episodes("train"), dm.episodes("val")],
                len(dm.readers),
                max(r.num_episodes for r in dm.readers),
                self.device,
            )

    def on_validation_start(self) -> None:
        dm = self.trainer.datamodule
        if self.tables is None and getattr(dm, "step_indices_only", False):
            self.build_tables(dm)

    def on_train_epoch_start(self) -> None:
        self.encoder.eval()  # frozen: no dropout

    def on_fit_start(self) -> None:
        dm = self.trainer.datamodule
        if self.tables is None and getattr(dm, "step_indices_only", False):
            self.build_tables(dm)
        if dm is not None and hasattr(dm, "episodes"):
            self.representation_metrics = self.measure_representation(dm.episodes("train"))
            if self.fit_seconds is not None:  # the report's cost table (issue 33)
                self.representation_metrics["fit_s"] = round(self.fit_seconds, 3)
                self.representation_metrics["fit_cached"] = self.fit_cached
            if getattr(self.actions, "fit_record", None):  # how long it trained, chosen on validation
                self.representation_metrics["fit"] = self.actions.fit_record

    @torch.no_grad()
    def measure_representation(self, episodes: Any) -> dict[str, Any]:
        """Compression and reconstruction on demos the representation was not fitted on: each
        demo cut into the chunks a rollout plays (every H steps), encoded and decoded (on the
        demo's own latents where the representation reads the state), by the representation as
        fitted, before the task fine-tunes it, also in a resumed run."""
        h, tokens, steps, error, malformed, chunks_seen = self.hparams.horizon, 0, 0, 0.0, 0, 0
        representation = self._as_fitted[0].to(self.device)
        self.encoder.eval()
        for ep in episodes:
            actions = np.asarray(ep["actions"], dtype=np.float64)
            chunks = episode_chunks(actions, h, stride=h)
            z = None
            if representation.conditioned:
                obs = {k: v.to(self.device) for k, v in ep["obs"].items()}
                emb = ep.get("task_emb")
                z = self.encoder.episode_latents(obs, None if emb is None else emb.to(self.device))[::h]
            sequences = representation.encode(chunks)
            decoded = representation.decode(sequences, z)
            played = (
                decoded.actions.cpu().double().numpy().reshape(-1, representation.action_dim)[: len(actions)]
            )
            tokens += sum(len(q) for q in sequences)
            steps += len(actions)
            error += float(np.abs(played - actions).sum())
            malformed += int(decoded.malformed.sum())
            chunks_seen += len(chunks)
        return {
            "tokens_per_step": tokens / max(steps, 1),
            "reconstruction_l1": error / max(steps * representation.action_dim, 1),
            "malformed_chunks": malformed,
            "chunks": chunks_seen,
            "steps": steps,
        }

    # --- latents and targets ----------------------------------------------------------------
    def batch_latent(self, batch: dict[str, Any]) -> torch.Tensor:
        """``z_t`` ``(B, D)`` of a batch's windows (the encoder is frozen), or of its steps from
        the tables."""
        if "obs" not in batch:
            assert self.tables is not None, "step-index batch before the tables were built"
            return self.tables.z[self.tables.flat(batch)]
        obs = {k: v[:, : self.history] for k, v in batch["obs"].items()}
        return self.latent_from_tokens(self.step_tokens(obs, batch.get("task_emb")))

    def target_tokens(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """Each window's chunk as tokens, padded ``(B, L)``, and the lengths ``(B,)``."""
        if "obs" not in batch:
            assert self.tables is not None, "step-index batch before the tables were built"
            return self.tables.targets(self.tables.flat(batch))
        h = self.hparams.horizon
        sequences = self.actions.encode(batch_chunks(batch["actions"][:, :h], batch["valid"][:, :h]))
        lengths = torch.tensor([len(s) for s in sequences], dtype=torch.long)
        tokens = torch.zeros(len(sequences), int(lengths.max()), dtype=torch.long)
        for i, s in enumerate(sequences):
            tokens[i, : len(s)] = torch.as_tensor(s, dtype=torch.long)
        return tokens.to(self.device), lengths.to(self.device)

    def demo_chunks(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """The demo's ``a_t .. a_{t+H-1}`` ``(B, H, A)`` of a batch and which are in its episode."""
        h = self.hparams.horizon
        if "obs" in batch:
            return batch["actions"][:, :h].float(), batch["valid"][:, :h]
        assert self.tables is not None, "step-index batch before the tables were built"
        return self.tables.chunks(self.tables.flat(batch), h)

    # --- losses -----------------------------------------------------------------------------
    def _step(self, batch: dict[str, Any], split: str) -> torch.Tensor:
        z = self.batch_latent(batch)
        tokens, lengths = self.target_tokens(batch)
        # loss_ce_chunk: -log p(x_1..x_L, EOS | z_t), the chunk's tokens teacher-forced
        loss = self.decoder.loss(z, tokens, lengths)
        logged = {"loss_ce_chunk": loss, "tokens_per_step": lengths.float().mean() / self.hparams.horizon}
        if self.tunes_representation:
            demo, valid = self.demo_chunks(batch)
            # loss_ft_decoder: L1 of the demo chunk decoded from its own tokens (steps in the episode)
            error = (self.actions.decode_tokens(tokens, z) - demo).abs().mean(-1)
            logged["loss_ft_decoder"] = (error * valid).sum() / valid.sum()
            loss = loss + self.hparams.ft_weight * logged["loss_ft_decoder"]
            logged["loss"] = loss
        if split == "val":
            chunks, malformed = self.plan_chunks(z)
            demo, valid = self.demo_chunks(batch)
            error = (chunks - demo).abs().mean(-1)  # (B, H) L1 per action dimension
            logged["first_action_l1"] = error[:, 0].mean()
            # chunk_l1: the error of all H actions the chunk plays open loop (steps in the episode)
            logged["chunk_l1"] = (error * valid).sum() / valid.sum()
            logged["malformed"] = malformed.float().mean()
        self.log_losses(split, logged, len(z), prog_bar="loss_ce_chunk")
        return loss

    # --- acting -----------------------------------------------------------------------------
    @torch.no_grad()
    def plan_chunks(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Chunks ``(N, H, A)`` for latents ``z``, and which decoded from malformed sequences."""
        sequences = self.decoder.generate(z, sample=bool(self.hparams.sample))
        decoded = self.actions.decode(sequences, z)
        return decoded.actions.to(z.device), decoded.malformed

    def make_agent(  # type: ignore[override]
        self, task_emb: np.ndarray | None, replan_every: int | None = None
    ) -> ChunkTokenAgent:
        """Plans chunks by decoding their tokens, plays them open loop."""
        every = replan_every if replan_every is not None else self.hparams.replan_every
        return ChunkTokenAgent(self, task_emb, self.history, every, self.device)
