"""`prise-study --status`'s tables: the time left per phase at its median job, the compute bound
(bare rates from the newest readable `bench/study.py` result, and a run's env and train steps at
those rates)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prise.core.phase_clock import TIMING_FILE, timing_file
from prise.experiments.plan import Job, Plan
from prise.study.wall_time import BENCHMARKS, bare_rates, compute_bound, run_phase_table, wall_time_table


def _bench(repo: Path, name: str, env_rate: float, train_rate: float) -> Path:
    path = repo / "results" / "bench" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    cell = {"bare_env_steps_per_s": env_rate, "bare_train_steps_per_s": train_rate}
    path.write_text(json.dumps({"methods": {"prise": cell}}))
    return path


def test_the_newest_readable_bench_gives_the_rates(tmp_path: Path) -> None:
    assert bare_rates(tmp_path) is None
    _bench(tmp_path, "study-2026-12-01.json", 100.0, 10.0)
    newest = _bench(tmp_path, "study-2026-12-17.json", 500.0, 50.0)
    (tmp_path / "results" / "bench" / "study-2026-12-18.json").write_text("{not json")  # skipped
    found = bare_rates(tmp_path)
    assert found == (newest, {"prise": (500.0, 50.0)})


def test_the_bound_is_the_runs_steps_at_the_bare_rates() -> None:
    timing = {"wall": 30.0, "counts": {"env_steps": 1000, "train_steps": 200}}
    assert compute_bound(timing, (500.0, 50.0)) == pytest.approx(1000 / 500 + 200 / 50)
    assert compute_bound({"counts": {"train_steps": 100}}, (500.0, 50.0)) == pytest.approx(2.0)


def test_the_time_left_is_the_unfinished_jobs_at_the_phases_median(tmp_path: Path) -> None:
    jobs = [Job(f"fewshot/{name}", "fit", group="prise") for name in "abcd"]
    plan = Plan(tmp_path, tmp_path, jobs, done=["fewshot/a", "fewshot/b"])
    for name, seconds in (("a", 60), ("b", 120)):
        path = tmp_path / BENCHMARKS / "fewshot" / f"{name}.tsv"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"s\th:m:s\n{seconds}\t0\n")
    # two jobs left at the median of 90 s; the total is of the timed ones
    assert "| prise | 2 / 4 | 2 | 1 min 30 s | 3 min 00 s | 3 min 00 s |" in wall_time_table(plan)
    plan.done = [j.id for j in jobs]
    assert "| prise | 4 / 4 | 2 | 1 min 30 s | 3 min 00 s | 0 min 00 s |" in wall_time_table(plan)


def test_the_per_run_table_holds_finished_runs_only(tmp_path: Path) -> None:
    jobs = [Job(f"fewshot/{name}", "fit", group="prise") for name in ("done", "running")]
    plan = Plan(tmp_path, tmp_path, jobs, done=["fewshot/done"])
    for name, wall in (("done", 600.0), ("running", 60.0)):  # the running one: its last checkpoint
        segment = {"wall": wall, "phases": {"training steps": wall}, "counts": {"train_steps": 10}}
        folder = tmp_path / "fewshot" / name
        folder.mkdir(parents=True)
        (folder / TIMING_FILE).write_text(json.dumps(timing_file([segment])))
    assert "| prise | 1 | 600 | " in run_phase_table(plan)
