"""The report's figures, PNGs beside its markdown: the mean per method (bars), the interval
estimates (rliable's plot: mean and IQM with 95% CIs, best and final checkpoint), success per
task (bars per method, std over seeds) and, for action representations, success against tokens
per action step."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from prise.core.atomic_write import atomic_path
from prise.report.runs import PROTOCOL_LABELS
from prise.report.statistics import PROTOCOLS, Interval, ScoreGrid

COLORS = {"best": "#4C72B0", "final": "#DD8452", "selected": "#55A868", "final_test": "#C44E52"}


def save_figure(fig: Any, path: Path) -> Path:
    """Write atomically (a reader never sees half a PNG), without the matplotlib version in its
    metadata, so regenerating a docs figure from the same numbers leaves git nothing to commit."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    return path


def new_figure(figsize: tuple[float, float]) -> Any:
    """A figure outside pyplot: no backend switched, nothing left open in a notebook's session."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def bar_chart(
    methods: list[str],
    means: Callable[[str, str], np.ndarray],
    labels: dict[str, str],
    path: Path,
    protocols: Sequence[str] = PROTOCOLS,
) -> Path:
    """Mean success per method, one bar per protocol (best and final checkpoint, or best, selected
    and final on test episodes) side by side, std over seeds as error bars; ``means(method,
    protocol)`` gives the per-seed means over tasks (0-1)."""
    x = np.arange(len(methods))
    fig = new_figure((1.6 * len(methods) + 2, 3.5))
    ax = fig.subplots()
    width = 0.76 / len(protocols)
    for k, proto in enumerate(protocols):
        vals = [100 * np.asarray(means(m, proto)) for m in methods]
        ax.bar(
            x + (k - (len(protocols) - 1) / 2) * width,
            [v.mean() for v in vals],
            width,
            yerr=[v.std() for v in vals],
            capsize=3,
            color=COLORS[proto],
            label=PROTOCOL_LABELS[proto],
        )
    ax.set_xticks(x, [labels.get(m, m) for m in methods])
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def interval_plot(
    agg: dict[str, dict[str, dict[str, Interval]]],
    labels: dict[str, str],
    path: Path,
    paper: dict[str, float] | None = None,
) -> Path:
    """rliable's interval-estimate figure: one panel per aggregate (mean, IQM), a row per method,
    its 95% CI as a bar and the point estimate as a tick, best and final checkpoint; the paper's
    figure (a mean) as a black cross in the mean panel."""
    methods = list(agg["best"])
    protocols = list(agg)
    fig = new_figure((9, 0.2 * len(protocols) * len(methods) + 0.15 * len(methods) + 1.4))
    axes = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(methods))[::-1]
    step = 0.6 / len(protocols)
    for ax, name in zip(axes, ("mean", "iqm"), strict=True):
        for k, proto in enumerate(protocols):
            offset = 0.3 - step / 2 - step * k
            for yi, m in zip(y, methods, strict=True):
                iv = agg[proto][m][name]
                ax.barh(
                    yi + offset,
                    100 * (iv.high - iv.low),
                    left=100 * iv.low,
                    height=0.87 * step,
                    color=COLORS[proto],
                    alpha=0.75,
                    label=PROTOCOL_LABELS[proto] if yi == y[0] else None,
                )
                half = 0.43 * step
                ax.plot([100 * iv.point] * 2, [yi + offset - half, yi + offset + half], color="k", lw=1.5)
        if name == "mean" and paper:
            marked = [(yi, paper[m]) for yi, m in zip(y, methods, strict=True) if m in paper]
            if marked:
                ax.scatter(
                    [v for _, v in marked],
                    [yi for yi, _ in marked],
                    marker="x",
                    color="k",
                    zorder=3,
                    label="paper",
                )
        ax.set_title({"mean": "mean", "iqm": "IQM"}[name])
        ax.set_xlabel("success rate (%)")
        ax.set_xlim(0, 100)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [labels.get(m, m) for m in methods])
    # below the panels: inside, it covers the bottom method's interval or the paper's cross
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=7, loc="lower center", ncol=len(names), frameon=False)
    fig.suptitle("95% stratified bootstrap confidence intervals (rliable)", fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return save_figure(fig, path)


def per_task_plot(grid: ScoreGrid, labels: dict[str, str], path: Path) -> Path:
    """Success per task, one bar per method (mean over seeds, std as error bars), a panel per
    checkpoint protocol."""
    from matplotlib import colormaps

    methods, tasks = grid.methods, grid.tasks
    fig = new_figure((1.5 * len(tasks) + 3, 3 * len(grid.protocols)))
    axes = fig.subplots(len(grid.protocols), 1, sharex=True)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(tasks))
    cmap = colormaps["tab10"]
    for ax, proto in zip(axes, grid.protocols, strict=True):
        for i, m in enumerate(methods):
            s = 100 * grid.scores[proto][m]
            ax.bar(
                x - 0.4 + (i + 0.5) * width,
                s.mean(0),
                width,
                yerr=s.std(0),
                capsize=2,
                color=cmap(i % 10),
                label=labels.get(m, m),
            )
        ax.set_ylabel(f"success % ({PROTOCOL_LABELS[proto]})", fontsize=8)
        ax.set_ylim(0, 100)
        ax.grid(axis="y", alpha=0.3)
    axes[-1].set_xticks(x, [t.removesuffix("-v3") for t in tasks])
    handles, names = axes[0].get_legend_handles_labels()  # above the panels, clear of the bars
    fig.legend(handles, names, fontsize=7, loc="upper center", ncol=len(names), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, path)


def tokens_plot(
    tokens_per_step: dict[str, float],
    agg: dict[str, dict[str, dict[str, Interval]]],
    labels: dict[str, str],
    path: Path,
) -> Path:
    """Success against tokens per action step (log scale), a panel per protocol: each token method's
    mean success with its 95% CI as error bars; a method without tokens (BC on the same encoder, the
    continuous reference) as a horizontal line with its interval as a band."""
    from matplotlib import colormaps
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    protocols = list(agg)
    fig = new_figure((4.2 * len(protocols), 3.6))
    axes = np.atleast_1d(fig.subplots(1, len(protocols), sharey=True))
    cmap = colormaps["tab10"]
    methods = list(agg[protocols[0]])
    for ax, proto in zip(axes, protocols, strict=True):
        for i, m in enumerate(methods):
            iv = agg[proto][m]["mean"]
            color = cmap(i % 10)
            if m not in tokens_per_step:
                ax.axhline(100 * iv.point, color=color, ls="--", lw=1, label=labels.get(m, m))
                ax.axhspan(100 * iv.low, 100 * iv.high, color=color, alpha=0.12)
                continue
            err = [[100 * (iv.point - iv.low)], [100 * (iv.high - iv.point)]]
            ax.errorbar(tokens_per_step[m], 100 * iv.point, yerr=err, fmt="o", capsize=3, color=color)
            ax.annotate(
                labels.get(m, m),
                (tokens_per_step[m], 100 * iv.point),
                fontsize=7,
                xytext=(4, 4),
                textcoords="offset points",
            )
        ax.set_xscale("log")
        if tokens_per_step:  # a decade or two: label round values, not matplotlib's crowded minor ticks
            low, high = min(tokens_per_step.values()) / 1.6, max(tokens_per_step.values()) * 1.6
            ax.set_xlim(low, high)
            ticks = [t for t in (0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50) if low <= t <= high]
            ax.xaxis.set_major_locator(FixedLocator(ticks))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("tokens per action step")
        ax.set_title(PROTOCOL_LABELS[proto], fontsize=9)
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (%), mean and 95% CI")
    if any(m not in tokens_per_step for m in methods):
        axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return save_figure(fig, path)
