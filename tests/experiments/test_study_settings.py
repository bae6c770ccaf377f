"""The settings a study compares a finished run by (`prise.experiments.settings`); tests/test_study.py
reruns a run whose settings changed."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.experiments.settings import run_settings

ACT = "configs/metaworld/act_state.yaml"


def test_settings_follow_the_config_chain_and_the_overrides() -> None:
    base = run_settings(ACT, [])
    assert base["model.init_args.chunk_size"] == 3  # act_state.yaml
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
