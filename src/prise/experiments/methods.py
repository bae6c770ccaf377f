"""The methods of the study tables, by name: what each is (its policy, whether it starts from
the stage-I checkpoint, the overrides that make it a variant) and its label in the report.

Adding a method to the tables is one entry here: a scale then lists it by name and names the
config of its policy (`Scale.configs`). Run folders and ``results.json`` carry the name (the
policy's ``method_name``); `prise.report.tables` labels the rows from here.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

NO_BPE = "--model.init_args.vocabulary=codes"  # PRISE without BPE: the C codes as the vocabulary


@dataclass(frozen=True)
class MethodEntry:
    """A method of the tables.

    Attributes:
        label: its row in the report's tables and figures.
        policy: the policy package it trains (`prise.policies.<policy>`); a scale maps it to a config.
        pretrained: whether it starts from the stage-I checkpoint (``--model.init_args.pretrained``).
        overrides: the arguments that make it a variant of its policy's config.
    """

    label: str
    policy: str
    pretrained: bool
    overrides: tuple[str, ...] = ()


METHODS: dict[str, MethodEntry] = {
    "bc_scratch": MethodEntry("BC scratch", "bc", False),
    "bc_pretrained": MethodEntry("BC pretrained", "bc", True),
    # the encoder-ablation's value of BC pretrained (`prise.experiments.ablations`), not a table row
    "bc_pretrained_frozen": MethodEntry(
        "BC pretrained (frozen)", "bc", True, ("--model.init_args.freeze_encoder=true",)
    ),
    "act": MethodEntry("ACT", "act", False),
    "act_pretrained": MethodEntry("ACT pretrained", "act", True),  # the paper's: a frozen stage-I encoder
    # ACT pretrained with the encoder fine-tuned (`--model.init_args.freeze_encoder=false`), not a table row
    "act_pretrained_finetuned": MethodEntry("ACT pretrained (fine-tuned)", "act", True),
    "prise_nobpe": MethodEntry("PRISE w/o BPE", "prise", True, (NO_BPE,)),
    "prise": MethodEntry("PRISE", "prise", True),
    # other action representations on the same frozen encoder (issue 33; `prise.policies.chunk_tokens`)
    "fast": MethodEntry("FAST", "chunk_tokens", True, ("--model.init_args.representation=fast",)),
    "bins": MethodEntry("bins", "chunk_tokens", True, ("--model.init_args.representation=bins",)),
    "fsq": MethodEntry("FSQ (QueST)", "chunk_tokens", True, ("--model.init_args.representation=fsq",)),
    "rvq": MethodEntry("RVQ (VQ-BeT)", "chunk_tokens", True, ("--model.init_args.representation=rvq",)),
}
# The paper's 5-shot table (MetaWorld and LIBERO-LONG), in its order.
FEWSHOT_TABLE = ("bc_scratch", "bc_pretrained", "act", "act_pretrained", "prise_nobpe", "prise")
# The representations compared on one harness (issue 33): BC on the same frozen encoder is the
# continuous reference row.
REPRESENTATION_TABLE = ("bc_pretrained_frozen", "prise_nobpe", "prise", "bins", "fast", "fsq", "rvq")


def method_labels() -> dict[str, str]:
    """Each method's report label, in `METHODS`' order (the tables' row order)."""
    return {name: entry.label for name, entry in METHODS.items()}


@dataclass(frozen=True)
class Method:
    """A method as a scale runs it: its entry's name, the config file of its policy at that scale,
    and the entry's ``pretrained`` and ``overrides``."""

    name: str  # the module's method_name (run folders are named after it)
    config: str
    pretrained: bool
    overrides: tuple[str, ...] = ()


def methods(names: Iterable[str], configs: Mapping[str, str]) -> list[Method]:
    """The `Method`s of ``names`` (keys of `METHODS`) with the config ``configs`` names for each
    one's policy."""
    out = []
    for name in names:
        if name not in METHODS:
            raise KeyError(f"method {name!r} is not in prise.experiments.methods.METHODS: {sorted(METHODS)}")
        entry = METHODS[name]
        if entry.policy not in configs:
            raise KeyError(f"method {name!r}: no config for policy {entry.policy!r} in {dict(configs)}")
        out.append(Method(name, configs[entry.policy], entry.pretrained, entry.overrides))
    return out
