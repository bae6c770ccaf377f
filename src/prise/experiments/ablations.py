"""The paper's ablations (Zheng et al., 2024, Sec. 5.4), one study flag each: what a value changes
in stage I, in stage II and in the few-shot runs of PRISE (or, for ACT's chunk size, of ACT; for
``bc_encoder``, a diagnostic of ours, of BC pretrained).

    prise-study cpu --ablation vocab_size --values 100 200 300 --seeds 0 1

A value that changes nothing in stage I reuses the study's own pretraining of that seed; a
vocabulary size re-runs only stage II on it (`prise tokenize`), never stage I.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

Overrides = Callable[[str], list[str]]


def _none(value: str) -> list[str]:
    return []


@dataclass(frozen=True)
class Ablation:
    """One ablated setting.

    Attributes:
        name: the flag (``--ablation NAME``).
        values: the paper's values (default of ``--values``).
        default: the value the main study uses (its runs are reused for it).
        pretrain: stage-I overrides for a value (empty: the main pretraining is reused).
        fewshot: few-shot overrides for a value.
        vocab_size: the value is a vocabulary size, built with `prise tokenize`.
        about: one line for ``--help`` and the report.
        method: the method whose few-shot runs the value changes (its `Method.name`).
        run_method: the ``method_name`` a value's runs get, when the value renames the method
            (a frozen BC encoder is ``bc_pretrained_frozen``); ``None``: ``method``.
        config_key: the config key a value sets; where the method's config chain sets it, that
            value is the main study's (its runs are the table's row), else ``default`` is.
    """

    name: str
    values: tuple[str, ...]
    default: str
    pretrain: Overrides = _none
    fewshot: Overrides = _none
    vocab_size: bool = False
    about: str = ""
    method: str = "prise"
    run_method: Callable[[str], str] | None = None
    config_key: str | None = None


def _bool(value: str) -> str:
    if value.lower() not in ("true", "false", "on", "off"):
        raise ValueError(f"expected on/off (or true/false), got {value!r}")
    return "true" if value.lower() in ("true", "on") else "false"


def _one_of(value: str, options: tuple[str, ...]) -> str:
    if value not in options:
        raise ValueError(f"expected one of {', '.join(options)}")
    return value


def _positive(value: str) -> str:
    if not float(value) > 0:
        raise ValueError("expected a positive number")
    return value


def _decoder_size(value: str) -> list[str]:
    """``WIDTHxDEPTH`` of the token decoder as its two overrides (4 heads: the width a multiple of 4)."""
    width, sep, depth = value.partition("x")
    if not (sep and width.isdigit() and depth.isdigit() and int(width) % 4 == 0 and int(depth) >= 1):
        raise ValueError("expected WIDTHxDEPTH, e.g. 64x1 (the width a multiple of the decoder's 4 heads)")
    return [f"--model.init_args.width={int(width)}", f"--model.init_args.depth={int(depth)}"]


def _frozen(value: str) -> str:
    if value not in ("finetuned", "frozen"):
        raise ValueError("expected finetuned or frozen")
    return "true" if value == "frozen" else "false"


ABLATIONS: dict[str, Ablation] = {
    a.name: a
    for a in (
        Ablation(
            "vocab_size",
            ("100", "200", "300"),
            "200",
            vocab_size=True,
            about="|V|, the BPE vocabulary size (stage II only, via prise tokenize)",
        ),
        Ablation(
            "num_codes",
            ("10", "20", "40"),
            "10",
            pretrain=lambda v: [f"--model.init_args.network.num_codes={int(v)}"],
            about="C, the codebook size of stage I",
        ),
        Ablation(
            "dynamics",
            ("on", "off"),
            "on",
            pretrain=lambda v: [f"--model.init_args.dynamics={_bool(v)}"],
            about="stage I with or without the forward-dynamics loss loss_dyn (compare zeta)",
        ),
        Ablation(
            "demos",
            ("25", "50", "100"),
            "100",
            pretrain=lambda v: [f"--data.init_args.max_demos_per_task={int(v)}"],
            about="N, pretraining demos per task",
        ),
        Ablation(
            "horizon",
            ("1", "3", "5"),
            "3",
            pretrain=lambda v: [f"--data.init_args.future={int(v)}"],
            fewshot=lambda v: [f"--data.init_args.future={int(v)}", f"--model.init_args.horizon={int(v)}"],
            about="K, the dynamics steps of stage I and the decoder horizon of stage III",
        ),
        Ablation(
            "bc_encoder",
            ("finetuned", "frozen"),
            "finetuned",
            method="bc_pretrained",
            run_method=lambda v: "bc_pretrained_frozen" if _frozen(v) == "true" else "bc_pretrained",
            fewshot=lambda v: [f"--model.init_args.freeze_encoder={_frozen(v)}"],
            about="BC pretrained's stage-I encoder fine-tuned (the table's) or frozen as PRISE's is; "
            "a diagnostic: does PRISE lose to BC pretrained by its frozen encoder or by its codes?",
        ),
        Ablation(
            "act_chunk",
            ("3", "5", "8", "10", "15"),
            "10",
            method="act",
            fewshot=lambda v: [
                f"--model.init_args.chunk_size={int(v)}",
                f"--data.init_args.future={int(v) - 1}",
            ],
            config_key="model.init_args.chunk_size",
            about="k, ACT's chunk size (the PRISE paper tuned it in {3, 5, 8, 10, 15})",
        ),
        Ablation(
            "token_decoder",
            ("64x1", "128x2"),
            "128x2",
            method="fast",
            fewshot=_decoder_size,
            about="the chunk representations' autoregressive token decoder, WIDTHxDEPTH (issue 33)",
        ),
        # The second fidelity pass (issue 32): each fix's before / after, the earlier choice a value.
        Ablation(
            "token_set",
            ("targets", "vocabulary"),
            "targets",
            fewshot=lambda v: [f"--model.init_args.token_set={_one_of(v, ('targets', 'vocabulary'))}"],
            config_key="model.init_args.token_set",
            about="the tokens pi chooses among: the demos' target tokens (the authors') or all |V| "
            "(this project's earlier choice)",
        ),
        Ablation(
            "act_encoder",
            ("frozen", "finetuned"),
            "frozen",
            method="act_pretrained",
            run_method=lambda v: "act_pretrained" if _frozen(v) == "true" else "act_pretrained_finetuned",
            fewshot=lambda v: [f"--model.init_args.freeze_encoder={_frozen(v)}"],
            about="ACT pretrained's stage-I encoder frozen (the paper's) or fine-tuned (the earlier choice)",
        ),
        Ablation(
            "loss_form",
            ("authors", "mean"),
            "authors",
            pretrain=lambda v: [f"--model.init_args.loss_form={_one_of(v, ('authors', 'mean'))}"],
            about="how stage I's Eq. 4 terms are reduced: the authors' sums or the earlier means",
        ),
        Ablation(
            "demo_draw",
            ("own", "first"),
            "own",
            fewshot=lambda v: (
                [] if _one_of(v, ("own", "first")) == "own" else ["--data.init_args.demo_seed=null"]
            ),
            about="each seed's own 5 demos of the pool (the authors') or the same first 5 for every seed",
        ),
        Ablation(
            "fewshot_lr",
            ("0.0001", "0.0003"),  # as the configs write them, so the main study's runs are a row
            "0.0003",
            fewshot=lambda v: [f"--model.init_args.lr={_positive(v)}"],
            config_key="model.init_args.lr",
            about="the few-shot learning rate (the paper: 1e-4 for 30,000 steps)",
        ),
    )
}


def check_values(ablation: Ablation, values: Sequence[str]) -> list[str]:
    """The values as the study uses them, or a clear error naming the bad one."""
    out = []
    for v in values:
        try:
            ablation.pretrain(v), ablation.fewshot(v)
            counted = ablation.vocab_size or ablation.name in ("num_codes", "demos", "horizon", "act_chunk")
            if counted and int(v) < 1:
                raise ValueError
        except ValueError as err:
            raise ValueError(
                f"--values {v!r} is not a valid {ablation.name} ({ablation.about})"
                + (f": {err}" if str(err) else "")
            ) from err
        out.append(v)
    return out
