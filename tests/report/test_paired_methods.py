"""Two methods of one archive, paired by seed: each seed's shared luck cancels."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from prise.report.paired_methods import paired_method_differences, paired_methods_markdown, shared_inputs
from prise.report.runs import RunResult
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
    one = _grid()
    one.seeds["bc_pretrained"] = [0]  # one shared seed: its point interval is no evidence
    one.scores["best"]["bc_pretrained"] = one.scores["best"]["bc_pretrained"][:1]
    assert "(1 shared seeds): not called (one seed) under best." in paired_methods_markdown(one, {}, reps=500)


def _run(method: str, seed: int, task: str, stage1: str | None, demos: str = "d") -> RunResult:
    rate = {task: 0.5}
    return RunResult(
        Path(f"{method}{seed}{task}"),
        method,
        seed,
        40,
        True,
        1000,
        2,
        rate,
        rate,
        stage1=stage1,
        data={f"{task}_demo.hdf5": f"sha256:{demos}{task}"},
    )


def test_the_pairs_shared_stage_one_and_demos_are_checked_by_hash_not_assumed() -> None:
    tasks = ["a-v3", "b-v3"]
    runs = [_run(m, s, t, f"stage{s}") for m in ("prise", "bc_pretrained") for s in (0, 1, 2) for t in tasks]
    assert shared_inputs(runs, "prise", "bc_pretrained", [0, 1, 2], tasks) == "same stage I and demos: 3 of 3"
    # seed 1's stage I retrained for BC pretrained came out different; seed 2's demos of b-v3 too
    runs[runs.index(next(r for r in runs if (r.method, r.seed) == ("bc_pretrained", 1)))].stage1 = "other"
    runs[-1].data = {"b-v3_demo.hdf5": "sha256:regenerated"}
    assert shared_inputs(runs, "prise", "bc_pretrained", [0, 1, 2], tasks) == (
        "**stage I and demos differ** for seeds 1, 2 (of 3)"
    )
    # BC from scratch starts from no stage I: only the demos are compared
    scratch = [_run("bc_scratch", s, t, None) for s in (0, 1) for t in tasks]
    prise = [r for r in runs if r.method == "prise"]
    assert shared_inputs(prise + scratch, "prise", "bc_scratch", [0, 1], tasks) == "same demos: 2 of 2"
    unnamed = [dataclasses.replace(r, data={}) for r in prise]  # version-1 results name no hashes
    assert shared_inputs(unnamed + scratch, "prise", "bc_scratch", [0, 1], tasks) == "-"


def test_the_table_carries_the_check_when_given_the_runs() -> None:
    grid = _grid()
    runs = [_run(m, s, t, "one") for m in ("prise", "bc_pretrained") for s in (0, 1, 2) for t in grid.tasks]
    text = paired_methods_markdown(grid, {"prise": "PRISE", "bc_pretrained": "BC pretrained"}, 2000, runs)
    assert "| PRISE - BC pretrained | +10.0 [+10.0, +10.0] | 3 | same stage I and demos: 3 of 3 |" in text
    assert "| seeds | inputs, by hash |" in text and "content hashes in results.json" in text


def test_prise_is_paired_with_the_from_scratch_baselines_too() -> None:
    # the paper's table holds BC from scratch and ACT (17.3 and 55.0); here they share each seed's
    # demos with PRISE, so they are paired by default like the pretrained baselines
    luck = np.array([[0.2, 0.4], [0.6, 0.3]])
    grid = ScoreGrid(
        tasks=["a-v3", "b-v3"],
        seeds={m: [0, 1] for m in ("prise", "bc_scratch", "act")},
        scores={"best": {"prise": luck, "bc_scratch": luck - 0.2, "act": luck + 0.05}},
        protocols=("best",),
    )
    labels = {"prise": "PRISE", "bc_scratch": "BC scratch", "act": "ACT"}
    text = paired_methods_markdown(grid, labels, reps=2000)
    assert "| PRISE - BC scratch | +20.0 [+20.0, +20.0] | 2 |" in text
    assert "| PRISE - ACT | -5.0 [-5.0, -5.0] | 2 |" in text


def test_a_stage_one_is_compared_by_its_weights_where_every_run_names_them() -> None:
    tasks = ["a-v3"]
    runs = [_run(m, s, "a-v3", f"file-{m}-{s}") for m in ("prise", "act_pretrained") for s in (0, 1)]
    # the files differ (each run folder is in its file) and no run names its weights: said so
    assert shared_inputs(runs, "prise", "act_pretrained", [0, 1], tasks) == (
        "**stage-I files differ** (weights not named by every run) for seeds 0, 1 (of 2)"
    )
    for r in runs:  # the same weights for both methods of a seed: the same stage I
        r.stage1_weights = f"weights-{r.seed}"
    assert shared_inputs(runs, "prise", "act_pretrained", [0, 1], tasks) == "same stage I and demos: 2 of 2"
    runs[-1].stage1_weights = "retrained-with-other-threads"  # act_pretrained's seed 1
    assert (
        shared_inputs(runs, "prise", "act_pretrained", [0, 1], tasks)
        == "**stage I differs** for seed 1 (of 2)"
    )
    runs[0].data = {"a-v3_demo.hdf5": "sha256:regenerated"}  # and prise's seed 0 read other demos
    assert shared_inputs(runs, "prise", "act_pretrained", [0, 1], tasks) == (
        "**stage I and demos differ** for seeds 0, 1 (of 2)"
    )
