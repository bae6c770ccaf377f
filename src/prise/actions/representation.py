"""The action-representation seam: what a policy over tokens needs of a representation.

A representation turns a demonstration's continuous actions into per-step targets and a chosen
token back into actions. The state encoder G is not part of it: every representation sees the
same ``z_t`` of the seed's stage-I encoder, so the representation is the only difference between
two policies. In the terms of PRISE (Zheng et al., 2024), which `prise.actions.prise` implements:

- **vocabulary**: tokens, each a sequence of *step codes* played one per step
  (`SkillTokenizer`: BPE tokens over C codes; or the C codes alone);
- **encode**: ``step_codes(z, a)``, one code per step of an episode; the vocabulary's
  ``relabel_many`` then gives each step its target token;
- **decode**: ``decode(z, code) -> a`` on the *current* latent, and ``code_losses(z, a)``, the
  action loss of every code at every step (the inner term of Eq. 6);
- **fit** on pretraining data: ``fit(episodes)``, for a representation that learns from the
  pretraining actions (PRISE's is fitted by stage I and II and arrives fitted);
- **save/load** inside a checkpoint: its weights are its ``state_dict`` (in the policy's), and
  ``state()`` holds the rest in plain types, given back to `build` as ``state``;
- **diagnostics**: ``diagnostics(codes)`` of encoded episodes (codes used, ...).

Adding a representation: a package under ``actions/``, a subclass of `ActionRepresentation`,
and one entry in `prise.actions.registry.REPRESENTATIONS` (or a class path in the config).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from prise.actions.skill_tokenizer import SkillTokenizer


class ActionRepresentation(nn.Module, ABC):
    """Base class of every action representation (see the module docstring)."""

    name: ClassVar[str]  # registry name
    vocabulary: SkillTokenizer

    @classmethod
    @abstractmethod
    def build(
        cls,
        stage1: nn.Module,
        record: Mapping[str, Any],
        vocabulary: str,
        state: Mapping[str, Any] | None,
    ) -> ActionRepresentation:
        """The representation on top of a stage-I network (its weights loaded) and its record
        (network and data spec, vocabulary); ``vocabulary`` is the policy's choice (``bpe`` or
        ``codes``); ``state`` is a saved ``state()`` (``None``: not fitted yet)."""

    @property
    def num_codes(self) -> int:
        """How many step codes there are (tokens are sequences of them)."""
        return self.vocabulary.num_codes

    @property
    def needs_fit(self) -> bool:
        """Whether `fit` must run on pretraining data before the representation can encode."""
        return False

    def fit(self, episodes: Iterable[Mapping[str, Any]]) -> None:
        """Fit on pretraining episodes (``{"obs", "actions", "task_emb"}``, tensors)."""

    def state(self) -> dict[str, Any]:
        """What `build` needs besides the weights, in plain types (checkpoints load ``weights_only``)."""
        return {}

    @abstractmethod
    def step_codes(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The code ``(...,)`` of each step from its latent ``(..., D)`` and action ``(..., A)``."""

    @abstractmethod
    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """Actions ``(N, A)`` of codes ``(N,)`` played at latents ``(N, D)``."""

    @abstractmethod
    def code_losses(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The action loss ``(..., C)`` of every code at latents ``(..., D)`` against ``(..., A)``."""

    def finetuned_parameters(self) -> Iterator[nn.Parameter]:
        """The parameters few-shot training fine-tunes (default: none; PRISE: the decoder psi)."""
        return iter(())

    def diagnostics(self, codes: Sequence[np.ndarray]) -> dict[str, Any]:
        """What encoded episodes say about the representation: codes used, tokens per step."""
        flat = np.concatenate(list(codes)) if len(codes) else np.zeros(0, np.int64)
        used = np.bincount(flat, minlength=self.num_codes) if flat.size else np.zeros(self.num_codes)
        return {
            "num_codes": self.num_codes,
            "vocab_size": len(self.vocabulary),
            "codes_used": int((used > 0).sum()),
            "steps": int(flat.size),
        }
