"""The bare rates `bench/study.py` measured, as committed in ``results/bench``: what a run's
environment and training steps cost with nothing else running (the study's compute bound, the
report's rollout cost against bare)."""

from __future__ import annotations

import json
from pathlib import Path

BENCH_FILES = "results/bench/study-*.json"  # `bench/study.py`'s output, committed


def bare_rates(repo: Path) -> tuple[Path, dict[str, tuple[float, float]]] | None:
    """The newest `bench/study.py` result under ``repo``: its file and, per method, the bare
    (environment steps/s, training steps/s); ``None`` where there is none (or it is unreadable)."""
    for path in sorted(repo.glob(BENCH_FILES), reverse=True):
        try:
            cells = json.loads(path.read_text())["methods"]
            rates = {
                m: (float(c["bare_env_steps_per_s"]), float(c["bare_train_steps_per_s"]))
                for m, c in cells.items()
            }
        except (OSError, ValueError, KeyError, TypeError):
            continue
        return path, rates
    return None
