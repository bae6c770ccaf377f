"""`prise-study --results`: a study's results without checkpoints, archived as runs finish and
restored on a fresh clone, where the restored runs count as finished (and their stage I is not
trained again)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

import prise.study.ablation_runs as ablation_runs
from prise.study.ablation_runs import ablate
from prise.study.archive import restore_results, save_results
from prise.study.settings import SETTINGS_FILE
from prise.study.study import SCALES, Study, _finished
from prise.training.tracking.run_naming import STAGE1_CKPT
from tests.test_report import _results

RUN = "fewshot/prise-metaworld-hand-insert-s0"


class FakeFit:
    """Stands in for `Study.fit`: "trains" an unfinished run by writing what a finished one leaves
    (stage-I checkpoint, settings, and results or zeta) and records ``(experiment, base, run)``;
    `generate` records ``("demos", root, "demos")``."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, str]] = []

    def __call__(
        self, study: Study, experiment: str, config: str, run, overrides, root=None, finished=None
    ) -> Path:  # type: ignore[no-untyped-def]
        base = Path(root or study.root)
        folder = base / experiment / run.name
        if not _finished(folder, experiment == "pretrain"):
            self.calls.append((experiment, base.name, run.name))
            (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
            (folder / "checkpoints" / STAGE1_CKPT).write_bytes(b"")
            (folder / SETTINGS_FILE).write_text("{}")
            if experiment == "fewshot":
                _results(folder, "prise", 0, [{"hand-insert-v3": 0.5}])
            else:
                (folder / "skill_vocabulary_stats.json").write_text('{"zeta": 0.25}')
        return folder


@pytest.fixture
def fake_fit(monkeypatch: pytest.MonkeyPatch) -> FakeFit:
    """`Study.fit` replaced by a `FakeFit`, and `Study.generate` by a record of its call."""
    fake = FakeFit()
    monkeypatch.setattr(Study, "fit", lambda self, *args, **kwargs: fake(self, *args, **kwargs))
    monkeypatch.setattr(Study, "generate", lambda self: fake.calls.append(("demos", self.root.name, "demos")))
    return fake


def _study_root(root: Path) -> None:
    """A study with one finished few-shot run, one finished pretraining, timings and a table."""
    run = root / "fewshot" / "prise-metaworld-hand-insert-s0"
    _results(run, "prise", 0, [{"hand-insert-v3": 0.5}])
    (run / SETTINGS_FILE).write_text('{"seed_everything": 0}')
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "last.ckpt").write_bytes(b"x" * 1000)
    stage = root / "pretrain" / "pretrain-metaworld-mt45-s0"
    (stage / "checkpoints").mkdir(parents=True)
    (stage / "checkpoints" / STAGE1_CKPT).write_bytes(b"x" * 1000)
    (stage / SETTINGS_FILE).write_text("{}")
    (stage / "skill_vocabulary_stats.json").write_text('{"zeta": 0.4}')
    (root / "timings.json").write_text(json.dumps({"prise": {RUN: 480.0}}))
    (root / "ablations").mkdir()
    (root / "ablations" / "dynamics.md").write_text("| table |\n")
    unfinished = root / "fewshot" / "bc_scratch-metaworld-hand-insert-s0"
    (unfinished / "checkpoints").mkdir(parents=True)


def test_the_archive_holds_results_not_checkpoints_and_restores_finished_runs(tmp_path: Path) -> None:
    root, archive, fresh = tmp_path / "study", tmp_path / "results", tmp_path / "clone"
    _study_root(root)
    written = save_results(root, archive)
    files = sorted(p.relative_to(archive).as_posix() for p in archive.rglob("*") if p.is_file())
    assert files == [
        "ablations/dynamics.md",
        "fewshot/prise-metaworld-hand-insert-s0/eval/results.json",
        f"fewshot/prise-metaworld-hand-insert-s0/{SETTINGS_FILE}",
        "pretrain/pretrain-metaworld-mt45-s0/skill_vocabulary_stats.json",
        f"pretrain/pretrain-metaworld-mt45-s0/{SETTINGS_FILE}",
        "timings.json",
    ]
    assert len(written) == len(files) and save_results(root, archive) == []  # up to date: nothing written

    restore_results(archive, fresh)
    run = fresh / "fewshot" / "prise-metaworld-hand-insert-s0"
    assert _finished(run, pretraining=False)  # the study skips it
    assert not (fresh / "ablations").exists()  # tables are the study's to remake
    assert json.loads((fresh / "timings.json").read_text()) == json.loads((root / "timings.json").read_text())


def test_a_runs_results_are_never_overwritten_and_timings_are_merged(tmp_path: Path) -> None:
    root, archive = tmp_path / "study", tmp_path / "results"
    _study_root(root)
    save_results(root, archive)
    archived = archive / "fewshot" / "prise-metaworld-hand-insert-s0" / "eval" / "results.json"
    archived.write_text(archived.read_text().replace('"seed": 0', '"seed": 7'))  # another result of that run
    with pytest.raises(ValueError, match="results.json differs from .*two results of one run"):
        save_results(root, archive)
    assert '"seed": 7' in archived.read_text()  # left as it was

    other = tmp_path / "other"
    _study_root(other)
    (other / "timings.json").write_text(
        json.dumps({"pretrain": {"pretrain/pretrain-metaworld-mt45-s1": 1300.0}})
    )
    (other / RUN / "eval" / "results.json").write_text(archived.read_text())
    save_results(other, archive)  # the same run's results now, and a time the archive lacks
    assert json.loads((archive / "timings.json").read_text()) == {
        "pretrain": {"pretrain/pretrain-metaworld-mt45-s1": 1300.0},
        "prise": {RUN: 480.0},
    }


def test_restoring_over_an_unfinished_run_of_that_name_is_refused(tmp_path: Path) -> None:
    root, archive, fresh = tmp_path / "study", tmp_path / "results", tmp_path / "clone"
    _study_root(root)
    save_results(root, archive)
    (fresh / RUN / "checkpoints").mkdir(parents=True)  # training here
    with pytest.raises(ValueError, match="an unfinished run of the same name is there"):
        restore_results(archive, fresh)
    assert not (fresh / "fewshot" / "prise-metaworld-hand-insert-s0" / "eval").exists()


def test_a_stage_one_whose_few_shot_runs_are_restored_is_not_trained_again(
    monkeypatch: pytest.MonkeyPatch, fake_fit: FakeFit, tmp_path: Path
) -> None:
    monkeypatch.setattr(ablation_runs, "ablation_table", lambda *args, **kwargs: "")
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"), data_dir=str(tmp_path / "data"))
    # seed 0's few-shot runs of both values restored from an archive: no checkpoints with them
    for base in ("study", "study/ablations/num_codes-20"):
        _results(tmp_path / base / RUN, "prise", 0, [{"hand-insert-v3": 0.4}])
    study = Study(scale, seeds=[0, 1], tasks=["hand-insert-v3"])
    ablate(study, "num_codes", ["10", "20"])
    assert sorted(c for c in fake_fit.calls if c[0] == "pretrain") == [
        ("pretrain", "num_codes-20", "pretrain-metaworld-mt45-s1"),
        ("pretrain", "study", "pretrain-metaworld-mt45-s1"),
    ]  # seed 1's only: seed 0's stage Is have nothing left to serve
    assert sorted(c[1] for c in fake_fit.calls if c[0] == "fewshot") == [
        "num_codes-20",
        "study",
    ]  # seed 1's runs
    progress = ablation_runs.ablation_progress(study, "num_codes", ["10", "20"])
    assert all(r.done for r in progress.runs.values())  # and the plan counts nothing left


def test_the_cli_archives_as_it_goes_and_a_fresh_root_trains_nothing_again(
    monkeypatch: pytest.MonkeyPatch, fake_fit: FakeFit, tmp_path: Path
) -> None:
    from prise.cli.study import main

    archive = tmp_path / "results"
    args = ["cpu", "--ablation", "dynamics", "--seeds", "0", "--tasks", "hand-insert-v3"]
    args += ["--results", str(archive)]
    data = str(tmp_path / "data")  # no demos there
    monkeypatch.setitem(
        SCALES, "cpu", dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "first"), data_dir=data)
    )
    assert main(args) == 0
    assert [c[0] for c in fake_fit.calls].count("demos") == 1
    assert len(fake_fit.calls) == 5  # the demos, each value's stage I and its one few-shot run
    table = (archive / "ablations" / "dynamics.md").read_text()
    assert "| off |" in table and "0.250" in table  # zeta read from the archived stats

    fake_fit.calls.clear()
    monkeypatch.setitem(
        SCALES, "cpu", dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "clone"), data_dir=data)
    )
    assert main(args) == 0
    assert fake_fit.calls == []  # everything restored: no demos, no stage I, no few-shot run again
    assert (tmp_path / "clone" / "ablations" / "dynamics.md").read_text() == table


def test_the_main_study_skips_a_stage_one_its_restored_runs_no_longer_need(
    fake_fit: FakeFit, tmp_path: Path
) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"), data_dir=str(tmp_path / "data"))
    _results(tmp_path / "study" / RUN, "prise", 0, [{"hand-insert-v3": 0.4}])  # restored, no checkpoints
    study = Study(scale, seeds=[0], tasks=["hand-insert-v3"], methods=["prise"])
    assert [r.done for r in study.plan()] == [True, True, True]  # stage I not needed, nor demos
    study.run()
    assert fake_fit.calls == []  # nothing trained, no demos made
    assert (tmp_path / "study" / "report.md").is_file()


def test_timings_of_the_earlier_format_are_archived_under_placeholder_names(tmp_path: Path) -> None:
    root, archive = tmp_path / "study", tmp_path / "results"
    _study_root(root)
    (root / "timings.json").write_text(json.dumps({"prise": [480.0, 500.0]}))  # times without their runs
    save_results(root, archive)
    assert json.loads((archive / "timings.json").read_text()) == {"prise": {"#1": 480.0, "#2": 500.0}}
