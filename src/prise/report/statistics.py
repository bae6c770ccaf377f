"""A study's aggregate statistics with rliable (Agarwal et al., "Deep Reinforcement Learning at
the Edge of the Statistical Precipice", NeurIPS 2021), the field's standard for few-seed results.

For each method and protocol (best-of-checkpoints and final checkpoint; with test episodes,
best-of-checkpoints, selected-on-validation and final, both scored on test episodes:
`prise.report.runs.PROTOCOL_LABELS`) the scores are a matrix of seeds x tasks (success rates). From it:

- **mean** and **IQM** (interquartile mean: the mean of the middle 50% of all seed x task scores,
  robust to one lucky or broken run) with 95% *stratified bootstrap* percentile intervals
  (seeds resampled with replacement within each task, as `rliable.library.get_interval_estimates`);
- **probability of improvement** P(X > Y): for each task the Mann-Whitney probability that a run
  of X beats a run of Y, averaged over tasks, with its bootstrap interval.

Only finished runs count, each method over the tasks every method ran and the seeds that ran all
of them. The bootstrap's random state is fixed, so a second report prints the same intervals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import trim_mean

from prise.report.runs import PROTOCOL_LABELS, RunResult, complete_seeds, protocols_of

PROTOCOLS = ("best", "final")  # runs without test episodes; `ScoreGrid.protocols` says which
# The comparisons the paper's claim rests on (PRISE against its strongest alternatives), then
# against the from-scratch baselines, the rest of the paper's table.
IMPROVEMENT_PAIRS = (
    ("prise", "prise_nobpe"),
    ("prise", "act_pretrained"),
    ("prise", "bc_pretrained"),
    ("prise", "bc_scratch"),
    ("prise", "act"),
    # the representations on one harness (issue 33): PRISE against each other one
    ("prise", "bc_pretrained_frozen"),
    ("prise", "bins"),
    ("prise", "fast"),
    ("prise", "fsq"),
    ("prise", "rvq"),
)
BOOTSTRAP_REPS = 50_000  # rliable's default
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Interval:
    """A point estimate and its 95% confidence interval (same units)."""

    point: float
    low: float
    high: float

    def percent(self) -> str:
        return f"{100 * self.point:.1f} [{100 * self.low:.1f}, {100 * self.high:.1f}]"

    def probability(self) -> str:
        return f"{self.point:.2f} [{self.low:.2f}, {self.high:.2f}]"

    def points(self) -> str:
        """A difference of success fractions, in signed points."""
        return f"{100 * self.point:+.1f} [{100 * self.low:+.1f}, {100 * self.high:+.1f}]"


@dataclass
class ScoreGrid:
    """Per protocol and method, the seeds x tasks matrix of success rates of finished runs.

    The tasks are every task a method ran, so a method still running (BC scratch on 3 of the 5
    tasks) does not shrink the others' intervals to its tasks: it is left out (``left_out``: the
    tasks it has) until a seed of it covers them all. Only where no method covers every task are
    the tasks those all of them share."""

    tasks: list[str]
    seeds: dict[str, list[int]]
    scores: dict[str, dict[str, np.ndarray]]  # protocol -> method -> (seeds, tasks)
    protocols: tuple[str, ...] = PROTOCOLS
    left_out: dict[str, int] = field(default_factory=dict)  # method -> how many of the tasks it ran

    @staticmethod
    def of(
        runs: Sequence[RunResult], methods: Sequence[str], protocols: Sequence[str] | None = None
    ) -> ScoreGrid:
        """The grid of ``methods`` over ``runs`` for ``protocols`` (default: `protocols_of` the runs)."""
        finished = [r for r in runs if r.finished]
        protocols = tuple(protocols or protocols_of(finished))
        by_method = {m: [r for r in finished if r.method == m] for m in methods}
        cells = {m: {(r.seed, t): r for r in rs for t in r.best} for m, rs in by_method.items() if rs}
        ran = {m: {t for _, t in cell} for m, cell in cells.items()}  # one run per (method, seed, task)
        gridded = [r for rs in by_method.values() for r in rs]
        tasks = sorted(set.union(*ran.values())) if ran else []
        done = complete_seeds(gridded, tasks)
        if not any(done.values()):
            tasks = sorted(set.intersection(*ran.values())) if ran else []
            done = complete_seeds(gridded, tasks) if tasks else {m: [] for m in cells}
        seeds: dict[str, list[int]] = {}
        scores: dict[str, dict[str, np.ndarray]] = {p: {} for p in protocols}
        left_out: dict[str, int] = {}
        for m, cell in cells.items():
            if not done[m]:
                left_out[m] = len(ran[m] & set(tasks))
                continue
            seeds[m] = done[m]
            for p in protocols:
                scores[p][m] = np.array([[getattr(cell[(s, t)], p)[t] for t in tasks] for s in seeds[m]])
        return ScoreGrid(tasks, seeds, scores, protocols, left_out)

    @property
    def methods(self) -> list[str]:
        return list(self.seeds)

    def cells(self, method: str, seeds: Sequence[int], tasks: Sequence[str], protocol: str) -> np.ndarray:
        """``method``'s (seeds, tasks) scores under ``protocol``, in the order given (for pairing)."""
        rows = [self.seeds[method].index(s) for s in seeds]
        cols = [self.tasks.index(t) for t in tasks]
        return self.scores[protocol][method][np.ix_(rows, cols)]


def stratified_resample(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` stratified bootstrap samples of a seeds x tasks matrix, ``(reps, seeds, tasks)``:
    each task's column resampled with replacement over its seeds, as `rliable.library.StratifiedBootstrap`."""
    n, tasks = scores.shape
    rows = rng.integers(0, n, size=(reps, n, tasks))
    return scores[rows, np.arange(tasks)]


def iqm(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean over all but the first axis (`rliable.metrics.aggregate_iqm`: scipy's
    25% trimmed mean of the flattened scores)."""
    return trim_mean(samples.reshape(len(samples), -1), 0.25, axis=1)


def improvement_probability(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 per task, averaged over tasks, for ``(reps, runs, tasks)`` samples
    (`rliable.metrics.probability_of_improvement`: the Mann-Whitney U statistic over n_x n_y)."""
    diff = x[:, :, None, :] - y[:, None, :, :]  # (reps, n_x, n_y, tasks)
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(1, 2)).mean(axis=-1)


def percentile_interval(point: float, samples: np.ndarray) -> Interval:
    """``point`` with the 95% percentile interval of its bootstrap ``samples``."""
    low, high = np.percentile(samples, [2.5, 97.5])  # rliable's default: the percentile interval
    return Interval(float(point), float(low), float(high))


def paired_difference(a: np.ndarray, b: np.ndarray, reps: int, seed: int) -> Interval:
    """The mean of ``a - b`` over paired (seeds, tasks) cells, with its 95% stratified bootstrap
    interval: seeds resampled within each task, the same draw for both, so a seed's luck cancels."""
    boot = stratified_resample(a - b, reps, np.random.default_rng(seed)).mean(axis=(1, 2))
    return percentile_interval(float((a - b).mean()), boot)


# rliable's own `get_interval_estimates` calls its metric once per replication: 45 ms for the
# probability of improvement here (scipy's mannwhitneyu), 37 min for 50,000 reps of one pair.
# The same resampling and definitions, vectorized, take well under a second; tests check the
# point estimates against rliable's metrics and the intervals against its bootstrap.
def aggregates(
    grid: ScoreGrid, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED
) -> dict[str, dict[str, dict[str, Interval]]]:
    """``[protocol][method]["mean" | "iqm"]`` with 95% stratified bootstrap intervals."""
    from rliable import metrics

    out: dict[str, dict[str, dict[str, Interval]]] = {}
    for p in grid.protocols:
        out[p] = {}
        for m, scores in grid.scores[p].items():  # each method its own fixed stream
            boot = stratified_resample(scores, reps, np.random.default_rng(seed))
            out[p][m] = {
                "mean": percentile_interval(metrics.aggregate_mean(scores), boot.mean(axis=(1, 2))),
                "iqm": percentile_interval(metrics.aggregate_iqm(scores), iqm(boot)),
            }
    return out


def improvements(
    grid: ScoreGrid,
    pairs: Sequence[tuple[str, str]] = IMPROVEMENT_PAIRS,
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, dict[tuple[str, str], Interval]]:
    """``[protocol][(x, y)]``: P(X > Y) with its 95% stratified bootstrap interval (both methods
    resampled), for the pairs whose methods both have scores."""
    from rliable import metrics

    out: dict[str, dict[tuple[str, str], Interval]] = {}
    for p in grid.protocols:
        out[p] = {}
        for x, y in pairs:
            if x not in grid.scores[p] or y not in grid.scores[p]:
                continue
            sx, sy = grid.scores[p][x], grid.scores[p][y]
            rng = np.random.default_rng(seed)
            boot = improvement_probability(
                stratified_resample(sx, reps, rng), stratified_resample(sy, reps, rng)
            )
            out[p][(x, y)] = percentile_interval(metrics.probability_of_improvement(sx, sy), boot)
    return out


def statistics_markdown(
    grid: ScoreGrid,
    agg: dict[str, dict[str, dict[str, Interval]]],
    poi: dict[str, dict[tuple[str, str], Interval]],
    labels: dict[str, str],
    paper: dict[str, float] | None = None,
    reps: int = BOOTSTRAP_REPS,
) -> str:
    """The aggregate table (`aggregates`: mean and IQM with intervals, best and final) and the
    improvement probabilities (`improvements`), as markdown; empty when no method has a finished
    run on every task."""
    if not grid.methods:
        return ""
    protocols = grid.protocols
    head = [
        "method",
        *(f"{k} ({PROTOCOL_LABELS[p]})" for p in protocols for k in ("mean", "IQM")),
        "seeds",
        *(["paper"] if paper is not None else []),
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in grid.methods:
        cells = [agg[p][m][k].percent() for p in protocols for k in ("mean", "iqm")]
        figure = [f"{paper[m]:.1f}" if m in paper else "-"] if paper is not None else []
        lines.append(
            f"| {labels.get(m, m)} | " + " | ".join([*cells, str(len(grid.seeds[m])), *figure]) + " |"
        )
    few = [m for m in grid.methods if len(grid.seeds[m]) < 2]
    notes = [
        f"Success %, point estimate [95% stratified bootstrap CI] over seeds x {len(grid.tasks)} tasks "
        f"({', '.join(t.removesuffix('-v3') for t in grid.tasks)}), finished runs only; "
        f"rliable's definitions, {reps} bootstrap replications."
    ]
    if grid.left_out:
        notes.append(
            "Left out until a seed of it has finished every one of these tasks: "
            + ", ".join(f"{labels.get(m, m)} ({n} of {len(grid.tasks)})" for m, n in grid.left_out.items())
            + "."
        )
    if few:
        notes.append(
            "With one seed the bootstrap has nothing to resample: the intervals of "
            + ", ".join(labels.get(m, m) for m in few)
            + " are a point."
        )
    text = "\n".join(lines) + "\n\n" + " ".join(notes)
    if any(poi[p] for p in protocols):
        pairs = [pair for pair in IMPROVEMENT_PAIRS if pair in poi["best"]]
        text += "\n\n| P(X > Y) | " + " | ".join(PROTOCOL_LABELS[p] for p in protocols) + " |\n"
        text += "|---|" + "---|" * len(protocols) + "\n"
        text += "\n".join(
            f"| {labels.get(x, x)} > {labels.get(y, y)} | "
            + " | ".join(poi[p][(x, y)].probability() for p in protocols)
            + " |"
            for x, y in pairs
        )
        text += (
            "\n\nProbability of improvement: per task, the chance a run of X scores higher than a run of Y "
            "(ties count half), averaged over tasks; 0.5 is no difference, [95% CI]."
        )
    return text
