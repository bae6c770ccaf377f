"""What stage I and II produced, said after they finish: codes used, the vocabulary reached
against the one asked for, tokens per step, zeta; and warnings that say what to try when the
codebook collapsed or BPE found far fewer tokens than asked (both would otherwise pass unsaid)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

SHORT_VOCABULARY = 0.5  # a vocabulary under half the asked size is worth a warning


def health_summary(stats: Mapping[str, Any], asked: int | None) -> str:
    """One line: codes used of C, |V| reached (of asked), tokens per step, zeta."""
    reached = f"{stats['vocab_size']}" + (f" of {asked} asked" if asked else "")
    tokens_per_step = stats["corpus_tokens"] / max(stats["corpus_codes"], 1)
    zeta = stats.get("zeta")
    return (
        f"stage I + II: {stats['codes_used']} of {stats['num_codes']} codes used; vocabulary {reached} "
        f"(longest {stats['max_token_length']} codes); {tokens_per_step:.2f} tokens per step"
        + (f"; zeta {zeta:.3g}" if isinstance(zeta, int | float) else "")
    )


def health_warnings(stats: Mapping[str, Any], asked: int | None) -> list[str]:
    """The warnings the stats call for, each with what to try."""
    warnings = []
    used, codes = int(stats["codes_used"]), int(stats["num_codes"])
    if codes > 1 and used < codes / 2:
        warnings.append(
            f"the codebook collapsed: stage I used {used} of its {codes} codes (>= 1% of steps each); "
            "train longer (--trainer.max_steps), check the demos' action scale, or compare zeta with "
            "a run of fewer codes (--model.init_args.network.num_codes)"
        )
    if codes == 1:
        warnings.append(
            "num_codes=1: every step gets the same code, so skills can only be runs of it; "
            "the paper uses C = 10 (--model.init_args.network.num_codes)"
        )
    if asked and stats["vocab_size"] < SHORT_VOCABULARY * asked:
        warnings.append(
            f"the vocabulary reached {stats['vocab_size']} of the {asked} tokens asked: BPE found no more "
            f"code pairs seen often enough in {stats['trajectories']} trajectories of {used} codes; "
            "ask for fewer (vocab_size), lower min_frequency, or pretrain on more demos"
        )
    return warnings
