"""`prise.report.paired_comparison`: two archives of the same methods paired by seed and task, the
difference with a paired bootstrap interval, through `prise-report --against` and a docs block."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.cli.report import main
from prise.report.doc_tables import block_text
from prise.report.paired_comparison import paired_differences
from prise.report.runs import find_results, load_run
from prise.report.tables import report
from tests.report.test_report import _results


def _archive(folder: Path, shift: dict[str, float], seeds: range = range(3)) -> list:
    """PRISE and BC over two tasks; each seed's luck (+0.1 per seed) shared by both archives."""
    for s in seeds:
        for t, base in (("a-v3", 0.5), ("b-v3", 0.3)):
            for m in ("prise", "bc_pretrained"):
                rate = base + 0.1 * s + shift[m]
                _results(folder / f"{m}{s}{t}", m, s, [{t: rate - 0.05}, {t: rate}])
    return [load_run(f) for f in find_results([folder])]


def test_runs_pair_by_seed_and_task_and_shared_luck_cancels(tmp_path: Path) -> None:
    hidden = _archive(tmp_path / "hidden", {"prise": 0.0, "bc_pretrained": -0.2})
    full = _archive(tmp_path / "full", {"prise": 0.0, "bc_pretrained": 0.0}, range(5))  # 2 seeds more
    tasks, seeds, diffs = paired_differences(hidden, full, ["prise", "bc_pretrained"], reps=500)
    assert tasks == ["a-v3", "b-v3"] and seeds == {"prise": [0, 1, 2], "bc_pretrained": [0, 1, 2]}
    this, that, diff = diffs["bc_pretrained"]["best"]
    assert this == pytest.approx(0.5 - 0.2) and that == pytest.approx(0.5)  # means over seeds 0-2 only
    # every paired cell differs by exactly -0.2: the seeds' luck cancels, so the interval is a point
    assert (diff.point, diff.low, diff.high) == pytest.approx((-0.2, -0.2, -0.2))
    assert diffs["prise"]["final"][2].point == pytest.approx(0.0)


def test_the_report_and_a_docs_block_show_the_paired_table(tmp_path: Path, capsys) -> None:
    _archive(tmp_path / "results" / "hidden", {"prise": 0.0, "bc_pretrained": -0.2})
    _archive(tmp_path / "results" / "full", {"prise": 0.0, "bc_pretrained": 0.0})
    text = report(
        [tmp_path / "results" / "hidden"],
        reps=300,
        against=[tmp_path / "results" / "full"],
        against_labels=("goal hidden", "full state"),
    )
    assert "| method | seeds | goal hidden (best / final) | full state (best / final) |" in text
    assert (
        "| BC pretrained | 3 | 30.0 / 30.0 | 50.0 / 50.0 | -20.0 [-20.0, -20.0] | -20.0 [-20.0, -20.0] |"
        in text
    )
    assert "- BC pretrained: goal hidden scores lower under best and final." in text
    assert "- PRISE: no difference detected." in text
    args = "results/hidden --reps 300 --against results/full --labels 'goal hidden' 'full state'"
    assert block_text("prise-report", args, tmp_path) == text


def test_one_paired_seed_calls_no_difference(tmp_path: Path) -> None:
    # its bootstrap resamples nothing: the interval is a point, -20 [-20, -20], and is no evidence
    _archive(tmp_path / "hidden", {"prise": 0.0, "bc_pretrained": -0.2}, range(1))
    _archive(tmp_path / "full", {"prise": 0.0, "bc_pretrained": 0.0})
    text = report([tmp_path / "hidden"], reps=300, against=[tmp_path / "full"], against_labels=("a", "b"))
    assert "| BC pretrained | 1 | 20.0 / 20.0 | 40.0 / 40.0 | -20.0 [-20.0, -20.0] |" in text
    assert "- BC pretrained: not called (one seed)." in text and "a scores lower" not in text


def test_labels_without_against_and_a_second_run_in_one_archive_are_refused(tmp_path: Path, capsys) -> None:
    _archive(tmp_path / "hidden", {"prise": 0.0, "bc_pretrained": 0.0})
    with pytest.raises(SystemExit):
        main([str(tmp_path / "hidden"), "--labels", "a", "b"])
    assert "--labels goes with --against" in capsys.readouterr().err
    other = tmp_path / "full"
    _archive(other, {"prise": 0.0, "bc_pretrained": 0.0})
    _results(other / "again", "prise", 0, [{"a-v3": 0.1}, {"a-v3": 0.2}])  # a second prise s0 a-v3
    with pytest.raises(ValueError, match="a second result of prise, seed 0, a-v3"):
        report([tmp_path / "hidden"], reps=300, against=[other])
    _results(tmp_path / "longer" / "r", "prise", 0, [{"a-v3": 0.1}, {"a-v3": 0.2}], episodes=20)
    with pytest.raises(ValueError, match="episodes per task and evaluation 20"):  # two protocols
        report([tmp_path / "hidden"], reps=300, against=[tmp_path / "longer"])
