"""`SkillTokenization`: stage II of PRISE, run at the end of stage-I training.

Encodes every training trajectory to one code per step (no augmentation), trains BPE over the
code sequences (each trajectory one word), saves the vocabulary in the run directory and in a
final checkpoint, and logs what it learned, with the paper's code-collapse diagnostic zeta of
the stage-I decoder (``stage2/zeta`` and ``skill_vocabulary_stats.json``).
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch

from prise.actions.episode_codes import encode_episodes
from prise.actions.prise.code_collapse import code_collapse_zeta
from prise.actions.prise.quantizer import codes_used
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.core.atomic_write import write_text_atomic
from prise.core.config_error import ConfigError
from prise.core.phase_clock import RUN_CLOCK
from prise.core.user_warning import warn_user
from prise.training.callbacks.plots import bar_plot, histogram, log_image
from prise.training.callbacks.run_folder import run_dir
from prise.training.callbacks.vocabulary_health import health_summary, health_warnings
from prise.training.tracking.run_naming import STAGE1_CKPT

VOCAB_FILE = "skill_vocabulary.json"
ZETA_STATES = 256  # latent states zeta averages over


class SkillTokenization(pl.Callback):
    """Build the skill vocabulary from the trained quantizer when fit ends.

    Under DDP only rank 0 encodes and trains BPE; the vocabulary is then broadcast, so every rank
    holds it and the final checkpoint (written by rank 0) carries it.

    Args:
        vocab_size: ``|V|``, including the C single codes (paper: 200).
        min_frequency: a pair must occur this often to be merged (reference: 5).
        max_token_length: longest token in codes (reference: 20).
        use_bpe: ``False`` gives the "PRISE without BPE" vocabulary (the C codes).
        top_k: how many of the most frequent tokens to log.
    """

    def __init__(
        self,
        vocab_size: int = 200,
        min_frequency: int = 5,
        max_token_length: int = 20,
        use_bpe: bool = True,
        top_k: int = 20,
    ) -> None:
        self.vocab_size, self.min_frequency, self.max_token_length = (
            vocab_size,
            min_frequency,
            max_token_length,
        )
        self.use_bpe, self.top_k = use_bpe, top_k
        self.stats: dict[str, Any] = {}
        self._built = False  # this fit's vocabulary
        self._latents: np.ndarray | None = None  # states zeta is measured at

    def encode_corpus(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, limit: int | None = None
    ) -> list[np.ndarray]:
        """One code sequence per training trajectory (the first ``limit`` only, if given), in
        datamodule order."""
        dm = trainer.datamodule
        if dm is None or not hasattr(dm, "episodes"):
            raise ValueError(
                "SkillTokenization needs a datamodule with episodes() (e.g. DemoDataModule) passed to fit"
            )
        episodes = dm.episodes("train")
        if limit is not None:
            episodes = [episodes[i] for i in range(min(limit, len(episodes)))]
        encoded = encode_episodes(
            pl_module.model,
            pl_module.model,
            episodes,
            pl_module.device,
            "stage II: encoding trajectories",
            latents=True,
        )
        corpus, latents = [], []
        for _, codes, z in encoded:
            corpus.append(codes)
            latents.append(z[:: max(1, len(z) // 4)])  # a few states per trajectory for zeta
        self._latents = np.concatenate(latents)[:ZETA_STATES] if latents else None
        return corpus

    def zeta(self, pl_module: pl.LightningModule) -> float | None:
        """The code-collapse diagnostic zeta at states of the encoded trajectories (see
        `prise.actions.prise.code_collapse`)."""
        if self._latents is None:
            return None
        model = pl_module.model
        z = torch.as_tensor(self._latents, device=pl_module.device)
        codebook = model.quantizer.embed(torch.arange(model.quantizer.num_codes, device=z.device))
        return code_collapse_zeta(model.decoder, z, codebook, samples=32)

    def build(self, corpus: list[np.ndarray], num_codes: int) -> SkillTokenizer:
        if not self.use_bpe:
            return SkillTokenizer.codes_only(num_codes)
        return SkillTokenizer.train(
            corpus, num_codes, self.vocab_size, self.min_frequency, self.max_token_length
        )

    def describe(self, tokenizer: SkillTokenizer, corpus: list[np.ndarray]) -> dict[str, Any]:
        """Vocabulary size, lengths, compression ratio (codes per token) and the most used tokens."""
        encoded = [tokenizer.encode(c) for c in corpus]
        n_codes = int(sum(len(c) for c in corpus))
        n_tokens = int(sum(len(e) for e in encoded))
        usage = Counter(t for e in encoded for t in e)
        lengths = tokenizer.token_lengths
        all_codes = np.concatenate(corpus) if corpus else np.zeros(0, dtype=np.int64)
        return {
            "vocab_size": len(tokenizer),
            "num_codes": tokenizer.num_codes,
            "codes_used": codes_used(torch.as_tensor(np.bincount(all_codes, minlength=tokenizer.num_codes))),
            "trajectories": len(corpus),
            "corpus_codes": n_codes,
            "corpus_tokens": n_tokens,
            "compression_ratio": n_codes / max(n_tokens, 1),
            "max_token_length": int(lengths.max()),
            "mean_token_length": float(lengths.mean()),
            "tokens_longer_than_one": int((lengths > 1).sum()),
            "top_tokens": [
                {"token": t, "codes": list(tokenizer.token_codes(t)), "count": c}
                for t, c in usage.most_common(self.top_k)
            ],
        }

    def on_fit_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._built = False
        num_codes = pl_module.model.quantizer.num_codes
        if self.use_bpe and self.vocab_size < num_codes:  # said now, not after stage I has trained
            raise ConfigError(
                f"SkillTokenization vocab_size={self.vocab_size} is below num_codes={num_codes}: the "
                "vocabulary holds every single code; set vocab_size >= num_codes (paper: 200 for C = 10)"
            )

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self.build_vocabulary(trainer, pl_module)

    def on_fit_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        # A run resumed after its last step skips the training loop (and on_train_end): it still
        # gets its vocabulary here.
        if not self._built:
            self.build_vocabulary(trainer, pl_module)

    def build_vocabulary(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        """Stage II on every rank's behalf: rank 0 encodes and trains BPE, all ranks get the result."""
        with RUN_CLOCK.measure("stage II"):
            self._build_vocabulary(trainer, pl_module)

    def _build_vocabulary(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._built = True
        # fast_dev_run checks the path end to end on a few episodes and, like Lightning, writes nothing.
        dry_run = bool(trainer.fast_dev_run)
        vocab: dict[str, Any] | None = None
        if trainer.is_global_zero:
            limit = int(trainer.fast_dev_run) if dry_run else None
            corpus = self.encode_corpus(trainer, pl_module, limit)
            tokenizer = self.build(corpus, pl_module.model.quantizer.num_codes)
            vocab = tokenizer.to_dict()
            self.stats = self.describe(tokenizer, corpus) | {"zeta": self.zeta(pl_module)}
            asked = self.vocab_size if self.use_bpe else None
            print(health_summary(self.stats, asked), flush=True)
            for warning in health_warnings(self.stats, asked):
                warn_user(warning)
            if not dry_run:
                self._write(trainer, tokenizer)
        vocab = trainer.strategy.broadcast(vocab, src=0)  # the other ranks wait here, then agree
        pl_module.skill_vocabulary = vocab
        if not dry_run:
            # weights_only said (a full checkpoint, its default): else Lightning logs that it defaulted
            trainer.save_checkpoint(run_dir(trainer) / "checkpoints" / STAGE1_CKPT, weights_only=False)

    def _write(self, trainer: pl.Trainer, tokenizer: SkillTokenizer) -> None:
        out = run_dir(trainer)
        path = tokenizer.save(out / VOCAB_FILE)
        write_text_atomic(out / "skill_vocabulary_stats.json", json.dumps(self.stats, indent=2))
        labels, counts = histogram(tokenizer.token_lengths)
        plot = bar_plot(
            out / "plots" / "token_lengths.png",
            labels,
            counts,
            f"Skill tokens by length (|V| = {len(tokenizer)})",
            "codes per token",
            "tokens",
        )
        log_image(trainer, "stage2/token_lengths", plot)
        metrics = {f"stage2/{k}": float(v) for k, v in self.stats.items() if isinstance(v, int | float)}
        for logger in trainer.loggers:
            logger.log_metrics(metrics, step=trainer.global_step)
        print(f"skill vocabulary: {path}", flush=True)

    def state_dict(self) -> dict[str, Any]:
        return {"stats": self.stats}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.stats = state_dict.get("stats", {})
