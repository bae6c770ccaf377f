"""`prise.report.statistics`: rliable's aggregates (mean, IQM, probability of improvement) with
stratified bootstrap intervals, and the report's statistics section, protocol check and figures."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from rliable import library, metrics

from prise.cli.report import main
from prise.report.runs import find_results, load_run
from prise.report.statistics import (
    Interval,
    ScoreGrid,
    aggregates,
    improvement_probability,
    improvements,
    iqm,
    stratified_resample,
)
from prise.report.tables import report
from tests.report.test_report import _results

RNG = np.random.default_rng(3)
# success rates of 40-episode evaluations: multiples of 1/40, ties included
X = np.round(RNG.uniform(0.2, 0.9, size=(4, 5)) * 40) / 40
Y = np.round(RNG.uniform(0.0, 0.7, size=(3, 5)) * 40) / 40


def _grid(**methods: np.ndarray) -> ScoreGrid:
    tasks = [f"t{i}" for i in range(next(iter(methods.values())).shape[1])]
    return ScoreGrid(
        tasks,
        {m: list(range(len(s))) for m, s in methods.items()},
        {"best": dict(methods), "final": dict(methods)},
    )


def test_resampling_is_stratified_by_task() -> None:
    boot = stratified_resample(X, 500, np.random.default_rng(0))
    assert boot.shape == (500, 4, 5)
    for t in range(5):  # a task's samples come from its own column only
        assert set(np.unique(boot[:, :, t])) <= set(X[:, t])
    assert len({tuple(b[:, 0]) for b in boot}) > 1  # and do vary


def test_statistics_match_rliables_definitions() -> None:
    boot_x = stratified_resample(X, 20, np.random.default_rng(1))
    boot_y = stratified_resample(Y, 20, np.random.default_rng(2))
    # per replication, exactly rliable's metrics
    np.testing.assert_allclose(iqm(boot_x), [metrics.aggregate_iqm(b) for b in boot_x])
    np.testing.assert_allclose(
        improvement_probability(boot_x, boot_y),
        [metrics.probability_of_improvement(bx, by) for bx, by in zip(boot_x, boot_y, strict=True)],
    )
    # and intervals that agree with rliable's own bootstrap (a different random stream)
    ours = aggregates(_grid(x=X), reps=4000)["best"]["x"]
    point, ci = library.get_interval_estimates(
        {"x": X},
        lambda s: np.array([metrics.aggregate_mean(s), metrics.aggregate_iqm(s)]),
        reps=4000,
        random_state=np.random.RandomState(0),
    )
    for i, name in enumerate(("mean", "iqm")):
        assert ours[name].point == pytest.approx(point["x"][i])
        assert ours[name].low == pytest.approx(ci["x"][0][i], abs=0.015)
        assert ours[name].high == pytest.approx(ci["x"][1][i], abs=0.015)
        assert ours[name].low < ours[name].point < ours[name].high


def test_probability_of_improvement_extremes() -> None:
    poi = improvements(_grid(prise=X, prise_nobpe=X, act_pretrained=X - 1.0), reps=1000)["best"]
    assert poi[("prise", "prise_nobpe")].point == 0.5  # the same runs: no difference
    assert poi[("prise", "act_pretrained")] == Interval(1.0, 1.0, 1.0)  # every run better
    assert ("prise", "bc_pretrained") not in poi  # a method not run is left out


def _study(folder, seeds: int = 3) -> None:
    """Two methods over two tasks and ``seeds`` seeds, PRISE the better one."""
    for s in range(seeds):
        for t, base in (("a-v3", 0.5), ("b-v3", 0.3)):
            _results(folder / f"p{s}{t}", "prise", s, [{t: base + 0.1 * s}, {t: base + 0.05 * s}])
            _results(folder / f"n{s}{t}", "prise_nobpe", s, [{t: base - 0.2}, {t: base - 0.3 + 0.05 * s}])


def test_report_has_intervals_and_is_reproducible(tmp_path) -> None:
    _study(tmp_path / "runs")
    text = report([tmp_path / "runs"], tmp_path / "out" / "report.md", paper="metaworld", reps=2000)
    lines = text.splitlines()
    row = next(line for line in lines if line.startswith("| PRISE | ") and "[" in line)
    cells = row.split(" | ")
    point, low, high = (float(v) for v in cells[1].replace("[", "").replace("]", "").replace(",", "").split())
    assert low < point < high and point == pytest.approx(100 * np.mean([0.5, 0.6, 0.7, 0.3, 0.4, 0.5]))
    assert cells[-1] == "66.8 |"  # the paper's figure beside it
    assert "| PRISE > PRISE w/o BPE | 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] |" in lines
    again = report([tmp_path / "runs"], paper="metaworld", reps=2000)
    assert again == text  # a second report prints the identical table
    # the same runs given one by one in another order (as a study's plan lists them), one twice
    folders = sorted((tmp_path / "runs").iterdir(), reverse=True)
    assert report([*folders, folders[0]], paper="metaworld", reps=2000) == text
    for name in ("report.png", "report_intervals.png", "report_tasks.png"):
        assert Image.open(tmp_path / "out" / name).size[0] > 300
    assert "![report_intervals](report_intervals.png)" in (tmp_path / "out" / "report.md").read_text()


def test_a_run_of_another_protocol_is_named(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    _study(tmp_path / "runs", seeds=2)
    _results(tmp_path / "runs" / "odd", "act", 0, [{"a-v3": 0.5}, {"a-v3": 0.5}], episodes=40)
    assert main([str(tmp_path / "runs")]) == 1
    err = capsys.readouterr().err
    assert "odd/eval/results.json: episodes per task and evaluation 40, but 8 other runs here have 10" in err
    (tmp_path / "runs" / "odd" / "eval" / "results.json").unlink()
    _results(tmp_path / "runs" / "short", "act", 0, [{"a-v3": 0.5}] * 5)  # 5 checkpoints, not 2
    assert main([str(tmp_path / "runs")]) == 1
    assert "short/eval/results.json: evaluated checkpoints 5" in capsys.readouterr().err
    (tmp_path / "runs" / "short" / "eval" / "results.json").unlink()
    _results(tmp_path / "runs" / "copy", "prise", 0, [{"a-v3": 0.5}, {"a-v3": 0.5}])
    assert main([str(tmp_path / "runs")]) == 1
    err = capsys.readouterr().err
    assert "a second result of prise, seed 0, a-v3" in err and "copy/eval/results.json" in err


def test_one_seed_says_its_intervals_are_points(tmp_path) -> None:
    _study(tmp_path / "runs", seeds=1)
    text = report([tmp_path / "runs"], reps=500)
    assert "With one seed the bootstrap has nothing to resample" in text


def test_a_method_still_running_is_left_out_and_does_not_shrink_the_others_tasks(tmp_path) -> None:
    _study(tmp_path / "runs")
    for s in range(2):  # BC scratch has finished a-v3 only
        _results(tmp_path / "runs" / f"b{s}", "bc_scratch", s, [{"a-v3": 0.9}, {"a-v3": 0.9}])
    text = report([tmp_path / "runs"], reps=500)
    assert "over seeds x 2 tasks (a, b)" in text  # not a-v3 alone, as the methods' intersection gave
    assert "Left out until a seed of it has finished every one of these tasks: BC scratch (1 of 2)." in text
    assert text.split("| method | mean (best)")[1].count("BC scratch") == 1  # its note, not a row
    # a seed of it on every task brings it in, with that seed alone
    _results(tmp_path / "runs" / "b0b", "bc_scratch", 0, [{"b-v3": 0.1}, {"b-v3": 0.1}])
    grid = ScoreGrid.of(_runs(tmp_path / "runs"), ["prise", "bc_scratch"])
    assert grid.tasks == ["a-v3", "b-v3"] and grid.seeds["bc_scratch"] == [0] and not grid.left_out


def test_where_no_method_ran_every_task_the_tasks_are_those_all_share(tmp_path) -> None:
    for t in ("a-v3", "b-v3"):
        _results(tmp_path / f"p{t}", "prise", 0, [{t: 0.5}, {t: 0.5}])
    for t in ("b-v3", "c-v3"):
        _results(tmp_path / f"n{t}", "prise_nobpe", 0, [{t: 0.4}, {t: 0.4}])
    grid = ScoreGrid.of(_runs(tmp_path), ["prise", "prise_nobpe"])
    assert grid.tasks == ["b-v3"] and grid.methods == ["prise", "prise_nobpe"] and not grid.left_out


def _runs(folder) -> list:
    return [load_run(p) for p in find_results([folder])]
