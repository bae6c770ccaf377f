"""The probabilities of improvement read out in words, generated with the table they come from, so a
page's stated answer is the archive's and cannot drift from its numbers.

A difference is called only where the 95% interval of P(X > Y) excludes 0.5, the reading Agarwal et
al. (NeurIPS 2021, Sec. 4) give the probability of improvement; an interval that holds 0.5 is "no
difference detected", which with few seeds is not evidence of no difference.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from prise.report.runs import PROTOCOL_LABELS
from prise.report.statistics import Interval

HIGHER, LOWER, UNDECIDED = "higher", "lower", "no difference detected"
# A bootstrap over seeds resamples nothing from one seed, so its interval is a point (or, against
# a method with more seeds, holds only the other side's spread): it cannot call a difference.
UNCALLED = "not called (one seed)"


def verdict(estimate: Interval, null: float = 0.5, seeds: int | None = None) -> str:
    """``higher`` where the interval lies above ``null`` (0.5 for a probability of improvement, 0
    for a difference), ``lower`` below it, else undecided; with ``seeds`` (the fewest either side
    had) under 2, `UNCALLED`."""
    if seeds is not None and seeds < 2:
        return UNCALLED
    if estimate.low > null:
        return HIGHER
    if estimate.high < null:
        return LOWER
    return UNDECIDED


def join_words(words: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def differences_in_words(intervals: Mapping[str, Interval], seeds: int) -> str:
    """Paired differences (``[protocol]``, success fractions; null 0) as ``lower under best; no
    difference detected under final (test)``: the figures grouped by `verdict`, in their order."""
    words: dict[str, list[str]] = {}
    for p, estimate in intervals.items():
        words.setdefault(verdict(estimate, null=0.0, seeds=seeds), []).append(PROTOCOL_LABELS[p])
    return "; ".join(f"{word} under {join_words(figures)}" for word, figures in words.items())


def plain_reading(
    poi: Mapping[str, Mapping[tuple[str, str], Interval]],
    labels: Mapping[str, str],
    seeds: Mapping[str, Sequence[int]],
    protocols: Sequence[str],
) -> str:
    """One line per compared pair: under which figures X scores higher than Y, lower, or neither,
    with the intervals behind each call and the seeds each side had; empty when nothing compares.

    Args:
        poi: ``[protocol][(x, y)]`` probabilities of improvement (`statistics.improvements`).
        labels: method name -> its label in the table.
        seeds: method name -> the seeds its scores cover.
        protocols: the figures, in the table's order.
    """
    pairs = [pair for pair in poi[protocols[0]] if all(pair in poi[p] for p in protocols)]
    if not pairs:
        return ""
    lines = []
    for x, y in pairs:
        by_verdict: dict[str, list[str]] = {}
        fewest = min(len(seeds[x]), len(seeds[y]))
        for p in protocols:
            by_verdict.setdefault(verdict(poi[p][(x, y)], seeds=fewest), []).append(p)
        parts = []
        for word in (HIGHER, LOWER, UNDECIDED, UNCALLED):
            figures = by_verdict.get(word, [])
            if not figures:
                continue
            named = join_words([PROTOCOL_LABELS[p] for p in figures])
            if word in (UNDECIDED, UNCALLED):
                parts.append(f"{word} under {named}")
            else:
                given = ", ".join(poi[p][(x, y)].probability() for p in figures)
                parts.append(f"{word} under {named} (P = {given})")
        lx, ly = labels.get(x, x), labels.get(y, y)
        lines.append(
            f"- {lx} against {ly} ({len(seeds[x])} and {len(seeds[y])} seeds): " + "; ".join(parts) + "."
        )
    return (
        "Read plainly (a difference is called only where the 95% interval of P(X > Y) excludes 0.5; "
        "with few seeds, no difference detected is not evidence of none):\n\n" + "\n".join(lines)
    )
