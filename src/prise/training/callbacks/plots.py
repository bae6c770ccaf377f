"""Small matplotlib figures saved as PNG in the run directory and, when wandb is active, logged."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def bar_plot(
    path: Path, labels: Sequence[Any], values: Sequence[float], title: str, xlabel: str, ylabel: str
) -> Path:
    """Write a bar chart to ``path`` (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar([str(x) for x in labels], values, color="#4C72B0")
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def line_plot(
    path: Path,
    series: dict[str, tuple[Sequence[float], Sequence[float]]],
    title: str,
    xlabel: str,
    ylabel: str,
) -> Path:
    """Write one line per ``label -> (x, y)`` to ``path`` (PNG); the first series is drawn bold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for i, (label, (x, y)) in enumerate(series.items()):
        ax.plot(x, y, marker="o", label=label, linewidth=2.5 if i == 0 else 1.0, alpha=1.0 if i == 0 else 0.7)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if len(series) > 1:
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def histogram(values: np.ndarray) -> tuple[list[int], list[int]]:
    """Counts of each integer value from 1 to max (for token lengths)."""
    top = int(values.max()) if values.size else 0
    labels = list(range(1, top + 1))
    return labels, [int((values == v).sum()) for v in labels]


def log_image(trainer: Any, key: str, path: Path) -> None:
    """Send a saved PNG to the wandb run, if the trainer logs to wandb."""
    from lightning.pytorch.loggers import WandbLogger

    for logger in getattr(trainer, "loggers", []):
        if isinstance(logger, WandbLogger):
            logger.log_image(key=key, images=[str(path)], step=trainer.global_step)
