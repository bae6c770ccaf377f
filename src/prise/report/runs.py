"""Runs' ``eval/results.json`` files, found under folders and read into `RunResult`."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from prise.core.phase_clock import TIMING_FILE
from prise.eval.results import RESULTS_FILE, ResultsFile

# A report's figures per run. ``best`` is the paper's: the best of the training's evaluations,
# picked and reported on the same (validation) episodes, so biased upwards. Runs scored on test
# episodes add ``selected`` (the checkpoint the validation episodes picked, on test episodes) and
# ``final_test`` (the final checkpoint on test episodes); ``final`` is the last validation evaluation.
VALIDATION_PROTOCOLS = ("best", "final")
TEST_PROTOCOLS = ("best", "selected", "final_test")
PROTOCOL_LABELS = {
    "best": "best",
    "final": "final",
    "selected": "selected (test)",
    "final_test": "final (test)",
}


@dataclass
class RunResult:
    """One run's per-task success at its best and at its final evaluated checkpoint (validation
    episodes), and, when it was scored on test episodes, at its selected and final checkpoint there."""

    path: Path
    method: str
    seed: int
    episodes_per_task: int | None
    finished: bool
    eval_seed: int
    evaluations: int  # evaluated checkpoints of the training's schedule
    best: dict[str, float]
    final: dict[str, float]
    selected: dict[str, float] = field(default_factory=dict)
    final_test: dict[str, float] = field(default_factory=dict)
    evaluation: dict = field(default_factory=dict)  # provenance's evaluation settings
    test_episodes_per_task: int | None = None
    test_seed: int | None = None
    representation: dict = field(default_factory=dict)  # compression and reconstruction (results.json)
    timing: dict = field(default_factory=dict)  # the run folder's timing.json total; {} without one
    stage1: str | None = None  # content hash of the stage-I checkpoint it started from (provenance)
    stage1_weights: str | None = None  # and of its weights and vocabulary (`eval/stage1_identity.py`)
    data: dict = field(default_factory=dict)  # demo file -> content hash (provenance)
    # a chunk planner's (plans, malformed) over every evaluation's rollouts; None where none counted
    plans: tuple[int, int] | None = None

    @property
    def tested(self) -> bool:
        """Scored on test episodes (the selected and the final checkpoint)."""
        return bool(self.selected and self.final_test)


def protocols_phrase(protocols: tuple[str, ...]) -> str:
    """How a table's footnote names its figures."""
    if protocols == VALIDATION_PROTOCOLS:
        return "best / final evaluated checkpoint"
    return " / ".join(PROTOCOL_LABELS[p] for p in protocols)


def protocols_of(runs: Iterable[RunResult]) -> tuple[str, ...]:
    """The figures a report of ``runs`` shows: with test scores when every finished run has them
    (a run still training has none yet; its cells fill in when it finishes)."""
    finished = [r for r in runs if r.finished]
    return TEST_PROTOCOLS if finished and all(r.tested for r in finished) else VALIDATION_PROTOCOLS


def complete_seeds(runs: Iterable[RunResult], tasks: Iterable[str]) -> dict[str, list[int]]:
    """Each method of ``runs`` with the seeds whose runs cover every one of ``tasks`` (sorted;
    empty where none does yet)."""
    tasks = set(tasks)
    ran: dict[str, dict[int, set[str]]] = defaultdict(lambda: defaultdict(set))  # method -> seed -> tasks
    for r in runs:
        ran[r.method][r.seed] |= set(r.best)
    return {m: sorted(s for s, done in by_seed.items() if done >= tasks) for m, by_seed in ran.items()}


def seed_count(seeds: Sequence[int] | set[int], complete: Sequence[int]) -> str:
    """The seeds a mean holds: all of them, or "k of n" while only k of the n have every task."""
    return f"{len(complete)} of {len(seeds)}" if complete and len(complete) < len(seeds) else str(len(seeds))


def seeds_phrase(seeds: Iterable[int]) -> str:
    """``seeds 0-3``, ``seeds 0, 1, 5`` or ``seed 5``: the seeds a report read, three or more
    consecutive seeds as a range."""
    values = sorted(set(seeds))
    groups: list[list[int]] = []
    for v in values:
        if groups and v == groups[-1][-1] + 1:
            groups[-1].append(v)
        else:
            groups.append([v])
    parts = [f"{g[0]}-{g[-1]}" if len(g) > 2 else ", ".join(map(str, g)) for g in groups]
    return ("seeds " if len(values) > 1 else "seed ") + ", ".join(parts)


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
    selected, final_test = results.test("selected"), results.test("final")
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
        selected={t: r.success_rate for t, r in selected.tasks.items()} if selected else {},
        final_test={t: r.success_rate for t, r in final_test.tasks.items()} if final_test else {},
        evaluation=dict(results.provenance.get("evaluation", {})),
        test_episodes_per_task=results.test_episodes_per_task,
        test_seed=results.test_seed,
        representation=dict(results.representation),
        timing=run_timing(path.parent.parent),
        stage1=results.provenance.get("stage1_checkpoint"),
        stage1_weights=results.provenance.get("stage1_weights"),
        data=dict(results.provenance.get("data", {})),
        plans=planned_chunks(results),
    )


def planned_chunks(results: ResultsFile) -> tuple[int, int] | None:
    """The chunks a chunk-token policy planned in all of a run's rollouts (every evaluation, on
    validation and test episodes) and how many decoded from malformed sequences; ``None`` for a
    run that counted none (another policy, or one from before the count, 2026-12-25)."""
    counted = [r for e in results.evaluations for r in e.tasks.values() if r.plans is not None]
    if not counted:
        return None
    return sum(r.plans or 0 for r in counted), sum(r.malformed_plans or 0 for r in counted)


def run_timing(run: Path) -> dict[str, Any]:
    """The ``timing.json`` total of the run folder ``run`` (its segments summed: a resumed run's
    parts); ``{}`` where there is none or it cannot be read (runs from before the phase clock), so
    reports that do not ask for costs never depend on it."""
    try:
        total = json.loads((run / TIMING_FILE).read_text())["total"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return dict(total) if isinstance(total, dict) else {}
