"""The results schema: one typed class for ``<run>/eval/results.json``, shared by the rollout
callback (writes), `prise eval` (writes beside it), `prise-report` and `prise-study` (read).

    {"version": 2, "method": "prise", "seed": 0, "tasks": [...], "episodes_per_task": 10,
     "eval_seed": 1000, "test_episodes_per_task": 10, "test_seed": 2000, "finished": true,
     "final_mean_success": 0.4, "best_mean_success": 0.5,
     "selected_test_mean_success": 0.45, "final_test_mean_success": 0.35,
     "evaluations": [{"epoch": 19, "step": 60, "source": "fit", "mean_success": 0.5,
                      "tasks": {"hand-insert-v3": {"success_rate": 0.5, "episodes": 10,
                                                   "successes": 5, "mean_length": 212.3}}}, ...,
                     # a chunk-token policy's tasks also hold "plans" and "malformed_plans"
                     {"step": 60, "source": "test_selected", ...}, {"step": 90, "source": "test_final", ...}],
     "provenance": {...}}

Selection never peeks at what it reports: the training's evaluations (``source: fit``) play
*validation* episodes (``eval_seed``); the checkpoint they pick (the best, earliest among equals)
and the final one are then scored on *test* episodes of another seed (``test_seed``), the
``test_selected`` and ``test_final`` evaluations. ``provenance`` (`prise.eval.provenance`) names the
data, stage-I checkpoint, code, versions, machine and evaluation settings behind the numbers.
Files of version 1 (no test episodes, no provenance) are still read.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from prise.core.atomic_write import write_text_atomic

RESULTS_FILE = "results.json"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
TRAINING_SOURCES = ("fit",)  # the training's own schedule, on validation episodes
TEST_SOURCES = {"selected": "test_selected", "final": "test_final"}  # scored on test episodes


class ResultsError(ValueError):
    """A results file that is missing, malformed or of another schema; the message names it."""


@dataclass(frozen=True)
class TaskResult:
    """One task's episodes in one evaluation; for a policy that plans chunks of tokens, also how
    many chunks its episodes planned and how many of those decoded from a malformed sequence
    (`prise.actions.chunk_representation`: one that is not a whole chunk; ``None`` for others)."""

    success_rate: float
    episodes: int
    successes: int
    mean_length: float
    plans: int | None = None
    malformed_plans: int | None = None

    @staticmethod
    def of(rows: Sequence[tuple[int, bool, int]], plans: tuple[int, int] | None = None) -> TaskResult:
        """From ``(episode, success, length)`` rows and the ``(plans, malformed)`` counts."""
        n = len(rows)
        successes = sum(bool(s) for _, s, _ in rows)
        return TaskResult(
            successes / n if n else 0.0,
            n,
            successes,
            sum(length for _, _, length in rows) / n if n else 0.0,
            *(plans or (None, None)),
        )

    def to_dict(self) -> dict[str, Any]:
        """Its fields, without the plan counts of a policy that plans none."""
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass(frozen=True)
class Evaluation:
    """One evaluated checkpoint: its epoch and step, every task's result, and what ran it
    (``fit``: the training's own schedule, on validation episodes; ``validate``: a later `prise
    validate`; ``test_selected`` / ``test_final``: the selected or final checkpoint on test episodes)."""

    epoch: int
    step: int
    tasks: dict[str, TaskResult]
    source: str = "fit"

    @property
    def mean_success(self) -> float:
        """The paper's figure: the mean over tasks of the per-task success rate."""
        return sum(t.success_rate for t in self.tasks.values()) / len(self.tasks) if self.tasks else 0.0

    @staticmethod
    def from_dict(e: Mapping[str, Any]) -> Evaluation:
        tasks = {
            t: TaskResult(
                float(r["success_rate"]),
                int(r["episodes"]),
                int(r["successes"]),
                float(r["mean_length"]),
                *(None if r.get(k) is None else int(r[k]) for k in ("plans", "malformed_plans")),
            )
            for t, r in e["tasks"].items()
        }
        for t, r in tasks.items():  # a rate above 1 would be reported as e.g. 750%
            if not (0.0 <= r.success_rate <= 1.0 and 0 <= r.successes <= r.episodes):
                raise ValueError(
                    f"evaluations[step {e['step']}].tasks[{t}]: success_rate {r.success_rate} for "
                    f"{r.successes} of {r.episodes} episodes; expected a rate in [0, 1] and "
                    "0 <= successes <= episodes"
                )
        return Evaluation(int(e["epoch"]), int(e["step"]), tasks, str(e.get("source", "fit")))

    def to_dict(self) -> dict[str, Any]:
        return {
            "epoch": self.epoch,
            "step": self.step,
            "source": self.source,
            "mean_success": self.mean_success,
            "tasks": {k: v.to_dict() for k, v in self.tasks.items()},
        }


@dataclass
class ResultsFile:
    """Every evaluation of one run.

    Args:
        method: the method's name (``prise``, ``bc_scratch``, ...).
        seed: the training seed (-1 when unknown).
        episodes_per_task: episodes per task in each validation evaluation.
        eval_seed: seed of the validation episodes (goal variations).
        finished: training ran to its end (not killed, not still running).
        evaluations: in the order they ran.
        test_episodes_per_task: episodes per task of the test scoring (``None``: none ran).
        test_seed: seed of the test episodes (``None``: none ran).
        provenance: what the numbers came from (`prise.eval.provenance.run_provenance`).
        representation: what the run's action representation measured on its own training demos,
            which it was not fitted on (``tokens_per_step``, ``reconstruction_l1``; none for a
            continuous policy).
        version: the schema version.
    """

    method: str
    seed: int
    episodes_per_task: int
    eval_seed: int
    finished: bool = False
    evaluations: list[Evaluation] = field(default_factory=list)
    test_episodes_per_task: int | None = None
    test_seed: int | None = None
    provenance: dict[str, Any] = field(default_factory=dict)
    representation: dict[str, Any] = field(default_factory=dict)
    version: int = SCHEMA_VERSION

    @property
    def tasks(self) -> list[str]:
        return sorted(self.evaluations[-1].tasks) if self.evaluations else []

    def training_evaluations(self) -> list[Evaluation]:
        """The evaluations of the training's schedule (all but test ones if none is marked so)."""
        untested = [e for e in self.evaluations if e.source not in TEST_SOURCES.values()]
        return [e for e in untested if e.source in TRAINING_SOURCES] or untested

    def test(self, which: str) -> Evaluation | None:
        """The ``selected`` or ``final`` checkpoint scored on test episodes (``None``: not scored)."""
        source = TEST_SOURCES[which]
        return next((e for e in reversed(self.evaluations) if e.source == source), None)

    def best(self) -> Evaluation:
        """The training evaluation with the highest mean success (the earliest among equals)."""
        return max(self.training_evaluations(), key=lambda e: e.mean_success)

    def final(self) -> Evaluation:
        """The training's last evaluation."""
        return self.training_evaluations()[-1]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "version": self.version,
            "method": self.method,
            "seed": self.seed,
            "tasks": self.tasks,
            "episodes_per_task": self.episodes_per_task,
            "eval_seed": self.eval_seed,
            "test_episodes_per_task": self.test_episodes_per_task,
            "test_seed": self.test_seed,
            "finished": self.finished,
        }
        if self.evaluations:
            out["final_mean_success"] = self.final().mean_success
            out["best_mean_success"] = self.best().mean_success
        for which in TEST_SOURCES:
            scored = self.test(which)
            if scored is not None:
                out[f"{which}_test_mean_success"] = scored.mean_success
        out["evaluations"] = [e.to_dict() for e in self.evaluations]
        out["provenance"] = self.provenance
        if self.representation:
            out["representation"] = self.representation
        return out

    def write(self, path: str | Path) -> Path:
        """Write atomically (a reader never sees half a file)."""
        return write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=2))

    @staticmethod
    def read(path: str | Path) -> ResultsFile:
        """Read and check a results file; errors name the file and the key."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError as err:
            raise ResultsError(f"{path}: no such results file") from err
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ResultsError(f"{path}: not JSON ({err})") from err
        try:
            return ResultsFile.from_dict(data)
        except (KeyError, TypeError, ValueError) as err:
            detail = f"missing key {err}" if isinstance(err, KeyError) else str(err)
            raise ResultsError(
                f"{path}: not a results file of schema versions {list(READABLE_VERSIONS)} ({detail})"
            ) from err

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> ResultsFile:
        version = int(data.get("version", SCHEMA_VERSION))  # files before the field were version 1
        if version not in READABLE_VERSIONS:
            raise ValueError(f"schema version {version}; this prise reads versions {list(READABLE_VERSIONS)}")
        evaluations = [Evaluation.from_dict(e) for e in data["evaluations"]]
        if not evaluations:
            raise ValueError("no evaluations")
        return ResultsFile(
            method=str(data["method"]),
            seed=int(data["seed"]),
            episodes_per_task=int(data["episodes_per_task"]),
            eval_seed=int(data["eval_seed"]),
            finished=bool(data.get("finished", False)),
            evaluations=evaluations,
            test_episodes_per_task=_optional_int(data.get("test_episodes_per_task")),
            test_seed=_optional_int(data.get("test_seed")),
            provenance=dict(data.get("provenance") or {}),
            representation=dict(data.get("representation") or {}),
            version=version,
        )


def _optional_int(value: Any) -> int | None:
    return None if value is None else int(value)
