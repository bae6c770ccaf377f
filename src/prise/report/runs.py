"""Runs' ``eval/results.json`` files, found under folders and read into `RunResult`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from prise.eval.results import RESULTS_FILE, ResultsFile


@dataclass
class RunResult:
    """One run's per-task success at its best and at its final evaluated checkpoint."""

    path: Path
    method: str
    seed: int
    episodes_per_task: int | None
    finished: bool
    eval_seed: int
    evaluations: int  # evaluated checkpoints of the training's schedule
    best: dict[str, float]
    final: dict[str, float]


def find_results(paths: Iterable[str | Path]) -> list[Path]:
    """``eval/results.json`` files in or under each path (a run folder or any folder above),
    sorted and each once: the order the folders come in (a study's plan, a shell glob) would
    otherwise change float sums, and so a rounded digit, and the bootstrap's resamples."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            found.append(p)
        elif (p / "eval" / RESULTS_FILE).is_file():
            found.append(p / "eval" / RESULTS_FILE)
        elif p.is_dir():
            found += p.rglob(f"eval/{RESULTS_FILE}")
        else:
            raise FileNotFoundError(f"{p}: no such run folder or results file")
    return [f for _, f in sorted({f.resolve(): f for f in found}.items())]


def load_run(path: Path) -> RunResult:
    """Read one results file (schema-checked; a clear error names the file and the key)."""
    results = ResultsFile.read(path)
    best, final = results.best(), results.final()
    return RunResult(
        path=path,
        method=results.method,
        seed=results.seed,
        episodes_per_task=results.episodes_per_task,
        finished=results.finished,
        eval_seed=results.eval_seed,
        evaluations=len(results.training_evaluations()),
        best={t: r.success_rate for t, r in best.tasks.items()},
        final={t: r.success_rate for t, r in final.tasks.items()},
    )
