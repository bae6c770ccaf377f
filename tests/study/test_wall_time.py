"""The compute bound in `prise-study --status`: bare rates from the newest readable
`bench/study.py` result, and a run's env and train steps at those rates."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from prise.study.wall_time import bare_rates, compute_bound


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
