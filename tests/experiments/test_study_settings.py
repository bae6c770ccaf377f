"""The settings a study compares a finished run by (`prise.experiments.settings`); tests/test_study.py
reruns a run whose settings changed."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.experiments.settings import run_settings

ACT = "configs/metaworld/act_state.yaml"


def test_settings_follow_the_config_chain_and_the_overrides() -> None:
    base = run_settings(ACT, [])
    assert base["model.init_args.chunk_size"] == 8  # act_state.yaml
    assert base["trainer.max_steps"] == 10000  # from its parent, fewshot_state.yaml
    assert base["trainer.accelerator"] == "cpu"  # and further up, common/cpu.yaml
    changed = run_settings(ACT, ["--model.init_args.chunk_size=10", "--data.init_args.tasks=[a-v3]"])
    assert changed["model.init_args.chunk_size"] == 10 and changed["data.init_args.tasks"] == ["a-v3"]
    with pytest.raises(ValueError, match="override 'chunk': expected --key=value"):
        run_settings(ACT, ["chunk"])


def test_a_record_of_the_earlier_package_layout_is_the_same_setting(tmp_path: Path) -> None:
    """The archive's records name prise.lit.* and prise.callbacks.*: still the same settings."""
    import json

    from prise.experiments.settings import settings_changes, write_settings

    now = run_settings(ACT, [])
    then = json.loads(
        json.dumps(now)
        .replace("prise.policies.act.policy", "prise.lit.act_policy")
        .replace("prise.training.callbacks.", "prise.callbacks.")
    )
    assert then != now and "prise.lit.act_policy.ActPolicy" in json.dumps(then)
    write_settings(tmp_path, then)
    assert settings_changes(tmp_path, now) == []
    write_settings(tmp_path, then | {"model.class_path": "prise.lit.bc_policy.BCPolicy"})
    assert settings_changes(tmp_path, now) == [
        "model.class_path: prise.policies.bc.policy.BCPolicy -> prise.policies.act.policy.ActPolicy"
    ]


def test_the_goal_hidden_study_hides_the_goal_in_stage_one_and_every_run(tmp_path: Path) -> None:
    """The observation diagnostic: its stage I and its few-shot runs all read the goal-zeroed
    state (a stage-I checkpoint refuses data of other observation keys, so both must)."""
    import dataclasses

    from prise.experiments.plan_builder import PlanBuilder
    from prise.experiments.scales import SCALES

    scale = dataclasses.replace(SCALES["cpu_goal_hidden"], root=str(tmp_path))
    jobs = PlanBuilder(scale, [0], methods=["prise", "bc_pretrained"]).study()
    fits = [j for j in jobs if j.kind == "fit"]
    assert len(fits) == 1 + 2 * 5 and any(j.pretraining for j in fits)
    hidden = "--data.init_args.obs_keys={state: state_goal_hidden}"
    assert all(hidden in j.args for j in fits)
    assert scale.root != SCALES["cpu"].root  # its runs never mix with the main study's
