"""`PriseRepresentation`: PRISE's action representation behind the seam of `ActionRepresentation`.

The stage-I action encoder and quantizer F give each step a code, ``F(sg(z_t), a_t)``; the
vocabulary is stage II's BPE skill tokens (``bpe``) or the C codes alone (``codes``: PRISE
without BPE); the decoder psi plays a code on the current latent, ``a_t = psi(z_t, e_t)``
(Zheng et al., 2024, Sec. 4). Few-shot training fine-tunes psi.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import torch
from torch import nn

from prise.actions.prise.network import PriseModel
from prise.actions.prise.stage1_record import Stage1CheckpointError
from prise.actions.representation import ActionRepresentation
from prise.actions.skill_tokenizer import SkillTokenizer


class PriseRepresentation(ActionRepresentation):
    """The action encoder, quantizer and decoder of a stage-I network, with a vocabulary.

    Args:
        action_encoder: maps ``(sg(z_t), a_t)`` to a query.
        quantizer: snaps a query to one of C codes.
        decoder: psi, ``(z_t, e_t) -> a_t``.
        vocabulary: the tokens (BPE skill tokens, or the C codes).
    """

    name = "prise"

    def __init__(
        self, action_encoder: nn.Module, quantizer: nn.Module, decoder: nn.Module, vocabulary: SkillTokenizer
    ) -> None:
        super().__init__()
        self.action_encoder, self.quantizer, self.decoder = action_encoder, quantizer, decoder
        self.vocabulary = vocabulary

    @classmethod
    def build(
        cls, stage1: nn.Module, record: Mapping[str, Any], vocabulary: str, state: Mapping[str, Any] | None
    ) -> PriseRepresentation:
        assert isinstance(stage1, PriseModel), "PRISE's representation is a stage-I PriseModel's"
        if vocabulary == "bpe":
            if record.get("vocabulary") is None:
                raise Stage1CheckpointError(
                    f"{record['path']}: not a finished stage-I checkpoint (no skill vocabulary)"
                )
            tokens = SkillTokenizer.from_dict(record["vocabulary"])
        else:
            tokens = SkillTokenizer.codes_only(stage1.quantizer.num_codes)
        return cls(stage1.action_encoder, stage1.quantizer, stage1.decoder, tokens)

    def step_codes(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.quantizer.codes_of(self.action_encoder(z, actions))

    def decode(self, z: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        return self.decoder.act(z, self.quantizer.embed(codes))

    def code_losses(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        codebook = self.quantizer.embed(torch.arange(self.quantizer.num_codes, device=z.device))
        return self.decoder.loss_per_code(z, codebook, actions)

    def finetuned_parameters(self) -> Iterator[nn.Parameter]:
        return self.decoder.parameters()
