"""A resumed study never reuses a finished run whose settings changed (`prise.study.settings`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import prise.study.study as study_module
from prise.study.settings import SETTINGS_FILE, run_settings
from prise.study.study import SCALES, Study
from prise.training.tracking.run_naming import RunName

ACT = "configs/metaworld/act_state.yaml"


def test_settings_follow_the_config_chain_and_the_overrides() -> None:
    base = run_settings(ACT, [])
    assert base["model.init_args.chunk_size"] == 3  # act_state.yaml
    assert base["trainer.max_steps"] == 6000  # from its parent, fewshot_state.yaml
    assert base["trainer.accelerator"] == "cpu"  # and further up, common/cpu.yaml
    changed = run_settings(ACT, ["--model.init_args.chunk_size=10", "--data.init_args.tasks=[a-v3]"])
    assert changed["model.init_args.chunk_size"] == 10 and changed["data.init_args.tasks"] == ["a-v3"]
    with pytest.raises(ValueError, match="override 'chunk': expected --key=value"):
        run_settings(ACT, ["chunk"])


def test_a_finished_run_with_other_settings_is_not_reused(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    ran: list[list[str]] = []
    run = RunName("act", "metaworld", "hand-insert", 0)
    study = Study(dataclasses.replace(SCALES["cpu"], root=str(tmp_path)))

    def fake_run(cmd: list[str], log: Path | None = None, on_start=None) -> float:  # type: ignore[no-untyped-def]
        ran.append(cmd)
        (tmp_path / "fewshot" / run.name).mkdir(parents=True, exist_ok=True)
        return 1.0

    monkeypatch.setattr(study_module, "_run", fake_run)
    monkeypatch.setattr(study_module, "_finished", lambda folder, pretraining: folder.is_dir())
    folder = study.fit("fewshot", ACT, run, ["--seed_everything=0"])
    assert (folder / SETTINGS_FILE).is_file() and len(ran) == 1
    assert study.fit("fewshot", ACT, run, ["--seed_everything=0"]) == folder and len(ran) == 1  # skipped
    with pytest.raises(RuntimeError) as err:  # the config's k changed since: refuse, name it
        study.fit("fewshot", ACT, run, ["--seed_everything=0", "--model.init_args.chunk_size=10"])
    assert f"{folder}: finished with other settings" in str(err.value)
    assert "model.init_args.chunk_size: 3 -> 10" in str(err.value) and len(ran) == 1
    (folder / SETTINGS_FILE).unlink()  # a run from before the records: reused as it was
    assert study.fit("fewshot", ACT, run, ["--model.init_args.chunk_size=10"]) == folder and len(ran) == 1


def test_a_record_of_the_earlier_package_layout_is_the_same_setting(tmp_path: Path) -> None:
    """The archive's records name prise.lit.* and prise.callbacks.*: still the same settings."""
    import json

    from prise.study.settings import settings_changes, write_settings

    now = run_settings(ACT, [])
    then = json.loads(json.dumps(now).replace("prise.policies.act.policy", "prise.lit.act_policy")
                      .replace("prise.training.callbacks.", "prise.callbacks."))  # fmt: skip
    assert then != now and "prise.lit.act_policy.ActPolicy" in json.dumps(then)
    write_settings(tmp_path, then)
    assert settings_changes(tmp_path, now) == []
    write_settings(tmp_path, then | {"model.class_path": "prise.lit.bc_policy.BCPolicy"})
    assert settings_changes(tmp_path, now) == [
        "model.class_path: prise.policies.bc.policy.BCPolicy -> prise.policies.act.policy.ActPolicy"
    ]
