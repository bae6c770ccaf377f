"""The report of runs scored on test episodes: three figures per method (best of the validation
evaluations, the selected checkpoint on test episodes, the final one on test episodes), and runs of
different evaluation settings refused with the setting named."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.eval.results import Evaluation, ResultsFile, TaskResult
from prise.report.tables import report

TASK = "t1-v3"
EVALUATION = {"episodes_per_task": 10, "seed": 1000, "test_episodes_per_task": 10, "test_seed": 2000}


def _rate(rate: float, episodes: int = 10, task: str = TASK) -> dict[str, TaskResult]:
    return {task: TaskResult(rate, episodes, round(rate * episodes), 100.0)}


def _tested_run(
    folder: Path,
    method: str,
    seed: int,
    val: list[float],
    selected: float,
    final: float,
    task: str = TASK,
    **setting: object,
) -> None:
    """A results.json as RolloutEvaluation writes it with test scoring: validation evaluations,
    then the selected (best validation step) and the final checkpoint on test episodes."""
    evaluations = [Evaluation(i, 10 * (i + 1), _rate(r, task=task)) for i, r in enumerate(val)]
    best = max(evaluations, key=lambda e: e.mean_success)
    evaluations += [
        Evaluation(best.epoch, best.step, _rate(selected, task=task), "test_selected"),
        Evaluation(len(val) - 1, 10 * len(val), _rate(final, task=task), "test_final"),
    ]
    ResultsFile(
        method,
        seed,
        10,
        1000,
        finished=True,
        evaluations=evaluations,
        test_episodes_per_task=10,
        test_seed=2000,
        provenance={"evaluation": EVALUATION | setting},
    ).write(folder / "eval" / "results.json")


def test_three_figures_side_by_side(tmp_path: Path) -> None:
    _tested_run(tmp_path / "p0", "prise", 0, [0.4, 0.9, 0.5], selected=0.6, final=0.3)
    _tested_run(tmp_path / "p1", "prise", 1, [0.7, 0.5, 0.5], selected=0.4, final=0.5)
    _tested_run(tmp_path / "b0", "bc_scratch", 0, [0.2, 0.1, 0.3], selected=0.2, final=0.2)
    text = report([tmp_path], reps=200)
    rows: dict[str, str] = {}
    for line in text.splitlines():  # the first table: per task and mean
        rows.setdefault(line.split(" | ")[0], line)
    # best of validation (0.9, 0.7) / selected on test (0.6, 0.4) / final on test (0.3, 0.5)
    assert "| 80.0 ± 10.0 / 50.0 ± 10.0 / 40.0 ± 10.0 |" in rows["| PRISE"]
    assert "**80.0 ± 10.0 / 50.0 ± 10.0 / 40.0 ± 10.0**" in rows["| PRISE"]
    assert "mean (selected (test))" in text and "IQM (final (test))" in text
    # P(improvement) under each figure: every PRISE run above BC scratch's under all three
    assert "| P(X > Y) | best | selected (test) | final (test) |" in text
    assert "| PRISE > BC scratch | 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] |" in text
    assert "10 test episodes per task (seed 2000)" in text and "validation episodes (seed 1000)" in text


def test_a_run_of_other_evaluation_settings_is_named(tmp_path: Path) -> None:
    _tested_run(tmp_path / "p0", "prise", 0, [0.4], selected=0.4, final=0.4)
    _tested_run(tmp_path / "p1", "prise", 1, [0.4], selected=0.4, final=0.4)
    _tested_run(tmp_path / "p2", "prise", 2, [0.4], selected=0.4, final=0.4, max_steps=200)
    with pytest.raises(ValueError, match=r"p2/eval/results.json: evaluation setting 'max_steps' 200"):
        report([tmp_path], reps=200)


def test_runs_of_other_tasks_share_a_table_but_not_another_env_of_one_task(tmp_path: Path) -> None:
    """Each run records its tasks' environments: two tasks' runs belong in one table (they name
    different tasks), but two environments of one task do not."""
    for name, task in (("p0", TASK), ("p1", "t2-v3")):
        _tested_run(tmp_path / name, "prise", 0, [0.4], selected=0.4, final=0.4, task=task, envs={task: task})
    text = report([tmp_path / "p0", tmp_path / "p1"], reps=200)
    assert "| PRISE |" in text
    _tested_run(tmp_path / "p2", "prise", 1, [0.4], selected=0.4, final=0.4, envs={TASK: "t1-v2"})
    with pytest.raises(
        ValueError, match=r"p2/eval/results.json: evaluation setting 'envs' runs t1-v3 in 't1-v2'"
    ):
        report([tmp_path], reps=200)


def test_runs_with_and_without_test_episodes_are_not_mixed(tmp_path: Path) -> None:
    _tested_run(tmp_path / "p0", "prise", 0, [0.4], selected=0.4, final=0.4)
    _tested_run(tmp_path / "p1", "prise", 1, [0.4], selected=0.4, final=0.4)
    ResultsFile("prise", 2, 10, 1000, True, [Evaluation(0, 10, _rate(0.5))]).write(
        tmp_path / "old/eval/results.json"
    )
    with pytest.raises(
        ValueError, match=r"old/eval/results.json: test episodes per task None, but 2 other runs here have 10"
    ):
        report([tmp_path], reps=200)


def test_a_version_1_file_still_reads_with_best_and_final(tmp_path: Path) -> None:
    ResultsFile(
        "prise", 0, 10, 1000, True, [Evaluation(0, 10, _rate(0.5)), Evaluation(1, 20, _rate(0.3))], version=1
    ).write(tmp_path / "r" / "eval" / "results.json")
    text = report([tmp_path], reps=200)
    assert "**50.0 / 30.0**" in text and "selected" not in text
