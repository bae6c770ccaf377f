"""The report's cost table (issue 33): fit seconds, training and rollout steps per second and
rollout against bare, read from each run's timing.json, results.json and the bench file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prise.report.tables import report
from tests.report.test_report import _results


def _timed_run(
    folder: Path, method: str, seed: int, train_s: float, eval_s: float, fit_s: float | None
) -> None:
    _results(folder, method, seed, [{"t1-v3": 0.5}, {"t1-v3": 0.6}])
    results = folder / "eval" / "results.json"
    data = json.loads(results.read_text())
    data["representation"] = {"tokens_per_step": 0.5, "reconstruction_l1": 0.1, "steps": 100}
    if fit_s is not None:
        data["representation"]["fit_s"] = fit_s
    results.write_text(json.dumps(data))
    total = {
        "wall": train_s + eval_s + 5,
        "phases": {
            "start-up": 5,
            "training steps": train_s,
            "eval/simulation": eval_s / 2,
            "eval/policy": eval_s / 2,
        },
        "counts": {"train_steps": 1000, "env_steps": 8000},
    }
    (folder / "timing.json").write_text(json.dumps({"version": 1, "segments": [total], "total": total}))


def _pretraining(folder: Path, wall: float, stage2: float) -> None:
    folder.mkdir(parents=True)
    total = {"wall": wall, "phases": {"training steps": wall - stage2, "stage II": stage2}, "counts": {}}
    (folder / "timing.json").write_text(json.dumps({"version": 1, "segments": [total], "total": total}))


def test_the_cost_table_reads_each_runs_timing_and_the_bench(tmp_path: Path) -> None:
    runs = tmp_path / "results" / "fewshot"
    _timed_run(runs / "fast-0", "fast", 0, train_s=100, eval_s=40, fit_s=12.0)  # 10 train steps/s, 200 env/s
    _timed_run(runs / "fast-1", "fast", 1, train_s=50, eval_s=20, fit_s=14.0)  # 20 and 400
    _timed_run(runs / "prise-0", "prise", 0, train_s=200, eval_s=80, fit_s=None)
    _results(runs / "bins-0", "bins", 0, [{"t1-v3": 0.5}, {"t1-v3": 0.6}])  # no timing.json: not a row
    _pretraining(tmp_path / "results" / "pretrain" / "s0", wall=1000, stage2=20)
    _pretraining(tmp_path / "results" / "pretrain" / "s1", wall=1240, stage2=40)
    bench = {
        "methods": {m: {"bare_env_steps_per_s": 400.0, "bare_train_steps_per_s": 30.0} for m in ("a", "b")}
    }
    (tmp_path / "results" / "bench").mkdir()
    (tmp_path / "results" / "bench" / "study-2026-01-01.json").write_text(json.dumps(bench))

    text = report([runs], reps=200, cost=True, pretrain=[tmp_path / "results" / "pretrain"], root=tmp_path)
    lines = text.splitlines()
    assert "| FAST | 13 | 15.0 | 300 | 0.75 | 2 |" in lines  # medians of (12, 14), (10, 20), (200, 400)
    assert "| PRISE | 30 (stage II) | 5.0 | 100 | 0.25 | 1 |" in lines
    head = lines.index("| method | fit (s) | train steps/s | rollout steps/s | vs bare | runs |")
    table = lines[head : lines.index("", head)]
    assert [row.split(" | ")[0] for row in table[2:]] == ["| PRISE", "| FAST"]  # bins has no timing.json
    assert "a median of 18 min per seed (2 pretraining runs)" in text  # (980 + 1200) / 2 s
    assert "400 steps/s, measured by `bench/study.py` (results/bench/study-2026-01-01.json)" in text
    assert "fit (s)" not in report([runs], reps=200)  # only when asked


def test_methods_picks_the_rows_and_an_unknown_one_is_named(tmp_path: Path) -> None:
    _results(tmp_path / "a", "prise", 0, [{"t1-v3": 0.5}])
    _results(tmp_path / "b", "bc_scratch", 0, [{"t1-v3": 0.2}])
    text = report([tmp_path], reps=200, methods=["prise"])
    assert "| PRISE | " in text and "| BC scratch | " not in text and "1 runs" in text
    with pytest.raises(ValueError, match=r"--methods fast: no run of it under"):
        report([tmp_path], reps=200, methods=["prise", "fast"])


def test_stage_i_is_timed_on_the_report_runs_own_seeds(tmp_path: Path) -> None:
    runs, pretrain = tmp_path / "fewshot", tmp_path / "pretrain"
    _timed_run(runs / "fast-0", "fast", 0, train_s=100, eval_s=40, fit_s=12.0)
    _pretraining(pretrain / "s0", wall=1200, stage2=0)  # 20 min
    _pretraining(pretrain / "s5", wall=6000, stage2=0)  # a seed no run of the report started from
    (pretrain / "s0" / "study_settings.json").write_text(json.dumps({"seed_everything": 0}))
    (pretrain / "s5" / "config.yaml").write_text("seed_everything: 5\n")
    text = report([runs], reps=200, cost=True, pretrain=[pretrain], root=tmp_path)
    assert "a median of 20 min per seed (1 pretraining runs)" in text
