"""The methods registry (`prise.experiments.methods`): every method a study runs is one entry, and
an added entry reaches the study's jobs and the report's rows with no other change."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from prise.experiments.libero import LIBERO
from prise.experiments.methods import METHODS, MethodEntry, methods
from prise.experiments.plan_builder import PlanBuilder
from prise.experiments.scales import SCALES
from prise.report.tables import report
from tests.report.test_report import _results

ROOT = Path(__file__).parents[2]


def test_every_scales_method_is_an_entry_with_its_policys_config() -> None:
    for scale in [*SCALES.values(), LIBERO]:
        for method in [*scale.methods, *getattr(scale, "multitask_methods", [])]:
            entry = METHODS[method.name]
            assert (method.pretrained, method.overrides) == (entry.pretrained, entry.overrides)
            assert (ROOT / method.config).is_file(), method.config


def test_an_unknown_method_or_policy_is_a_clear_error() -> None:
    with pytest.raises(KeyError, match="'fast_bc' is not in prise.experiments.methods.METHODS"):
        methods(["fast_bc"], {"bc": "bc.yaml"})
    with pytest.raises(KeyError, match="method 'act': no config for policy 'act'"):
        methods(["act"], {"bc": "bc.yaml"})


def test_a_new_entry_reaches_the_study_and_the_report(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(
        METHODS, "bc_wide", MethodEntry("BC wide", "bc", False, ("--model.init_args.lr=0.01",))
    )
    configs = {"bc": "configs/quickstart/bc.yaml", "prise": "configs/quickstart/fewshot.yaml"}
    scale = dataclasses.replace(SCALES["quickstart"], methods=methods(["prise", "bc_wide"], configs))
    jobs = {j.id: j for j in PlanBuilder(scale, [0], None, None, ROOT).study()}
    (job,) = [j for i, j in jobs.items() if i.startswith("fewshot/bc_wide-metaworld-stick-pull")]
    assert "--model.init_args.lr=0.01" in job.args and "configs/quickstart/bc.yaml" in " ".join(job.args)
    _results(tmp_path / "a", "bc_wide", 0, [{"t1-v3": 0.5}])
    _results(tmp_path / "b", "prise", 0, [{"t1-v3": 0.2}])
    rows = report([tmp_path]).splitlines()[2:4]
    assert rows[0].startswith("| PRISE |") and rows[1].startswith("| BC wide | 50.0")  # METHODS' order
