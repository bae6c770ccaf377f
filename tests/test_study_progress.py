"""`prise-study`'s expected wall time before it starts and its progress line per finished run
(`prise.study.progress`), with the study's commands recorded instead of run."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

import prise.study.study as study_module
from prise.study.progress import PlannedRun, StudyProgress, duration
from prise.study.study import SCALES, Study


def test_durations_read_as_people_write_them() -> None:
    assert [duration(45), duration(754), duration(3900)] == ["45 s", "12 min 34 s", "1 h 05 min"]


def test_own_timings_replace_the_scales_figure(tmp_path: Path) -> None:
    runs = [PlannedRun("pretrain", "p", done=True), PlannedRun("act", "a0"), PlannedRun("act", "a1"),
            PlannedRun("prise", "x")]  # fmt: skip
    progress = StudyProgress(runs, tmp_path, {"act": 600})
    assert progress.remaining() == (1200, 1)  # two ACT runs at 10 min, PRISE not timed yet
    assert (
        "4 runs, 1 already done; expected wall time ~20 min 00 s + 1 runs not timed yet"
        in progress.announce()
    )
    line = progress.finished("a0", 300.0, resumed=False)
    assert line.startswith("[2/4] a0 (5 min 00 s) · elapsed ") and line.endswith(
        "remaining ~5 min 00 s + 1 runs not timed yet"
    )
    assert json.loads((tmp_path / "timings.json").read_text()) == {"act": {"a0": 300.0}}
    progress.finished("x", 50.0, resumed=True)  # part of a run: not a timing
    assert json.loads((tmp_path / "timings.json").read_text()) == {"act": {"a0": 300.0}}
    assert StudyProgress(runs, tmp_path, {}).expected("act") == 300.0  # a resumed study reads them back


def test_the_remaining_time_is_shared_by_the_study_processes(tmp_path: Path) -> None:
    runs = [PlannedRun("act", "a0"), PlannedRun("act", "a1"), PlannedRun("act", "a2")]
    alone = StudyProgress(runs, tmp_path, {"act": 600})
    shared = StudyProgress(runs, tmp_path, {"act": 600}, processes=lambda: 2)
    assert alone.announce().endswith("expected wall time ~30 min 00 s (3 act x 10 min 00 s)")
    assert shared.finished("a0", 600.0, resumed=False).endswith(
        "remaining ~10 min 00 s (shared by 2 study processes)"
    )


def test_a_broken_timings_file_is_named(tmp_path: Path) -> None:
    (tmp_path / "timings.json").write_text("{not json")
    with pytest.raises(ValueError, match="timings.json: not a study timings file"):
        StudyProgress([], tmp_path, {})


def test_the_study_prints_its_expected_time_and_a_line_per_run(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ran: list[list[str]] = []

    def fake_run(cmd: list[str], log: Path | None = None, on_start=None) -> float:  # type: ignore[no-untyped-def]
        ran.append(cmd)
        return 5.0 if "prise.cli.data" in cmd else 100.0

    real_finished = study_module._finished
    monkeypatch.setattr(study_module, "_run", fake_run)
    # a run counts as finished right after its command ran (or when it really is, on disk)
    monkeypatch.setattr(
        study_module, "_finished", lambda f, p: real_finished(f, p) or bool(ran and "fit" in ran[-1])
    )
    monkeypatch.setattr(study_module, "report", lambda folders, out, paper: "table")
    scale = dataclasses.replace(
        SCALES["quickstart"], root=str(tmp_path / "study"), data_dir=str(tmp_path / "data")
    )
    stage1 = (
        tmp_path
        / "study"
        / "pretrain"
        / "pretrain-metaworld-10tasks-s0"
        / "checkpoints"
        / "prise_stage1.ckpt"
    )
    stage1.parent.mkdir(parents=True)
    stage1.write_bytes(b"")  # seed 0's stage I is already done
    folder_name = Study(scale).plan()[1].name
    assert folder_name == "pretrain/pretrain-metaworld-10tasks-s0"
    ran.clear()
    Study(scale).run()
    out = capsys.readouterr().out.splitlines()
    # demos 34 s + BC 2 x 62 s + PRISE 2 x 98 s, the quickstart's measured figures
    assert (
        out[0]
        == "study: 6 runs, 1 already done; expected wall time ~5 min 54 s (1 demos x 34 s, 2 bc_scratch x 1 min 02 s, 2 prise x 1 min 38 s)"
    )
    lines = [line for line in out if line.startswith("[")]
    assert [line.split(" · ")[0] for line in lines] == [
        "[2/6] demos (10 s)",
        "[3/6] fewshot/bc_scratch-metaworld-stick-pull-s0 (1 min 40 s)",
        "[4/6] fewshot/prise-metaworld-stick-pull-s0 (1 min 40 s)",
        "[5/6] fewshot/bc_scratch-metaworld-pick-place-wall-s0 (1 min 40 s)",
        "[6/6] fewshot/prise-metaworld-pick-place-wall-s0 (1 min 40 s)",
    ]
    # once BC and PRISE ran, their own time (100 s) is the estimate of the rest
    assert lines[2].endswith("remaining ~3 min 20 s") and lines[-1].endswith("remaining ~0 s")
    timings = json.loads((tmp_path / "study" / "timings.json").read_text())
    assert {k: sorted(v.values()) for k, v in timings.items()} == {
        "bc_scratch": [100.0, 100.0], "demos": [10.0], "prise": [100.0, 100.0]
    }  # fmt: skip
    assert set(timings["prise"]) == {
        "fewshot/prise-metaworld-stick-pull-s0",
        "fewshot/prise-metaworld-pick-place-wall-s0",
    }
