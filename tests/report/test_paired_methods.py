"""Two methods of one archive, paired by seed: each seed's shared luck cancels."""

from __future__ import annotations

import numpy as np
import pytest

from prise.report.paired_methods import paired_method_differences, paired_methods_markdown
from prise.report.statistics import ScoreGrid


def _grid() -> ScoreGrid:
    luck = np.array([[0.0, 0.1], [0.3, 0.4], [0.5, 0.2]])  # 3 seeds x 2 tasks, shared by both methods
    prise = np.vstack([luck + 0.1, [[0.9, 0.9]]])  # PRISE also has a seed 7 that BC never ran
    return ScoreGrid(
        tasks=["a-v3", "b-v3"],
        seeds={"prise": [0, 1, 2, 7], "bc_pretrained": [0, 1, 2]},
        scores={"best": {"prise": prise, "bc_pretrained": luck}},
        protocols=("best",),
    )


def test_a_paired_difference_cancels_the_seeds_shared_luck_and_skips_unshared_seeds() -> None:
    shared, diffs = paired_method_differences(_grid(), pairs=[("prise", "bc_pretrained")], reps=2000)
    assert shared == {("prise", "bc_pretrained"): [0, 1, 2]}  # seed 7 has no partner
    d = diffs["best"][("prise", "bc_pretrained")]
    # every pair differs by exactly 0.1, so every bootstrap draw gives 0.1, however much seeds vary
    assert d.point == pytest.approx(0.1) and d.low == pytest.approx(0.1) and d.high == pytest.approx(0.1)


def test_the_table_states_its_difference_in_points_and_words() -> None:
    text = paired_methods_markdown(_grid(), {"prise": "PRISE", "bc_pretrained": "BC pretrained"}, reps=2000)
    assert "| PRISE - BC pretrained | +10.0 [+10.0, +10.0] | 3 |" in text
    assert "- PRISE against BC pretrained (3 shared seeds): higher under best." in text
    assert paired_methods_markdown(ScoreGrid([], {}, {"best": {}}, ("best",)), {}) == ""
