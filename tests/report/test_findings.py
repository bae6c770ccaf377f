"""`prise.report.findings`: the probabilities of improvement read out in words, a difference called
only where the 95% interval excludes 0.5, and the reading in every report with statistics."""

from __future__ import annotations

from prise.report.findings import HIGHER, LOWER, UNCALLED, UNDECIDED, plain_reading, verdict
from prise.report.statistics import Interval
from prise.report.tables import report
from tests.report.test_report_stats import _study


def test_a_difference_is_called_only_outside_one_half() -> None:
    assert verdict(Interval(0.7, 0.51, 0.9)) == HIGHER
    assert verdict(Interval(0.3, 0.1, 0.49)) == LOWER
    assert verdict(Interval(0.7, 0.5, 0.9)) == UNDECIDED  # touching 0.5 is not outside it
    assert verdict(Interval(0.45, 0.2, 0.7)) == UNDECIDED
    # one seed: the bootstrap resamples nothing, so even an interval clear of 0.5 calls nothing
    assert verdict(Interval(0.9, 0.9, 0.9), seeds=1) == UNCALLED
    assert verdict(Interval(0.9, 0.9, 0.9), seeds=2) == HIGHER


def test_each_pair_groups_its_figures_by_verdict() -> None:
    poi = {
        "best": {("prise", "bc"): Interval(0.8, 0.6, 0.95), ("prise", "act"): Interval(0.5, 0.3, 0.7)},
        "selected": {("prise", "bc"): Interval(0.55, 0.35, 0.75), ("prise", "act"): Interval(0.2, 0.05, 0.4)},
        "final_test": {("prise", "bc"): Interval(0.6, 0.52, 0.7), ("prise", "act"): Interval(0.4, 0.2, 0.6)},
    }
    text = plain_reading(
        poi, {"prise": "PRISE", "bc": "BC"}, {"prise": [0, 1, 2], "bc": [0, 1], "act": [0, 1]}, list(poi)
    )
    lines = text.splitlines()
    assert (
        "- PRISE against BC (3 and 2 seeds): higher under best and final (test) "
        "(P = 0.80 [0.60, 0.95], 0.60 [0.52, 0.70]); no difference detected under selected (test)."
    ) in lines
    assert (
        "- PRISE against act (3 and 2 seeds): lower under selected (test) (P = 0.20 [0.05, 0.40]); "
        "no difference detected under best and final (test)."
    ) in lines
    seeds = {"prise": [0, 1, 2], "bc": [0], "act": [0, 1]}
    one_seed = plain_reading(poi, {"prise": "PRISE"}, seeds, list(poi))
    assert "- PRISE against bc (3 and 1 seeds): not called (one seed) under best, selected" in one_seed
    assert plain_reading({"best": {}}, {}, {}, ["best"]) == ""  # nothing compared: nothing said


def test_the_report_states_its_reading_under_its_table(tmp_path) -> None:
    _study(tmp_path / "runs")  # PRISE better on every run
    text = report([tmp_path / "runs"], reps=500)
    assert "- PRISE against PRISE w/o BPE (3 and 3 seeds): higher under best and final" in text
    assert text.index("| P(X > Y) |") < text.index("Read plainly")
