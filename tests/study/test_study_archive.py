"""`prise-study --results`: a study's results and stage Is without its other checkpoints, archived
as runs finish and restored on a fresh clone, where the restored runs count as finished
(tests/test_study.py runs a restored archive through the engine)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from prise.core.phase_clock import TIMING_FILE
from prise.eval.stage1_identity import stage1_weights_hash
from prise.experiments.plan import Job
from prise.experiments.settings import SETTINGS_FILE
from prise.study.archive import restore_results, save_results
from prise.study.job import finished
from prise.study.stage1_archive import RESUME_ONLY
from prise.training.tracking.run_naming import STAGE1_CKPT
from tests.report.test_report import _results

RUN = "fewshot/prise-metaworld-hand-insert-s0"
BENCHMARK = "s\th:m:s\n480.0\t0:08:00\n"  # Snakemake's benchmark file, abridged
STAGE1 = "pretrain/pretrain-metaworld-mt45-s0"


def _stage1_checkpoint(path: Path, seed: int = 0) -> None:
    """A stage-I checkpoint as Lightning writes one: weights, settings, vocabulary, and the state
    only resuming reads (Adam's moments, the loops, the callbacks')."""
    torch.manual_seed(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    weights = {"model.encoder.weight": torch.randn(8, 4), "model.codebook": torch.randn(10, 3)}
    torch.save(
        {
            "state_dict": weights,
            "hyper_parameters": {"network": {"num_codes": 10}, "data_spec": {"action_dim": 4}},
            "datamodule_hyper_parameters": {"data_dir": "data/metaworld_state"},
            "skill_vocabulary": {"merges": [[1, 2]], "vocab_size": 11},
            "global_step": 8729,
            "optimizer_states": [{"state": {0: {"exp_avg": torch.randn(8, 4)}}}],
            "loops": {"fit_loop": {"epoch_progress": 7}},
            "callbacks": {"ModelCheckpoint": {"best_model_path": "runs/x/last.ckpt"}},
        },
        path,
    )


def _study_root(root: Path) -> None:
    """A study with one finished few-shot run, one finished pretraining, a job's time and a table."""
    run = root / "fewshot" / "prise-metaworld-hand-insert-s0"
    _results(run, "prise", 0, [{"hand-insert-v3": 0.5}])
    (run / SETTINGS_FILE).write_text('{"seed_everything": 0}')
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "last.ckpt").write_bytes(b"x" * 1000)
    (run / TIMING_FILE).write_text('{"total": {"wall": 312.5}}')
    stage = root / "pretrain" / "pretrain-metaworld-mt45-s0"
    _stage1_checkpoint(stage / "checkpoints" / STAGE1_CKPT)
    (stage / SETTINGS_FILE).write_text("{}")
    (stage / "metrics.csv").write_text("step,train/loss\n24,1.6510867\n")
    (stage / "skill_vocabulary_stats.json").write_text('{"zeta": 0.4}')
    (root / ".study" / "benchmarks" / "fewshot").mkdir(parents=True)
    (root / ".study" / "benchmarks" / f"{RUN}.tsv").write_text(BENCHMARK)
    (root / "ablations").mkdir()
    (root / "ablations" / "dynamics.md").write_text("| table |\n")
    unfinished = root / "fewshot" / "bc_scratch-metaworld-hand-insert-s0"
    (unfinished / "checkpoints").mkdir(parents=True)


def test_the_archive_holds_results_and_stage_is_no_other_checkpoint_and_restores_finished_runs(
    tmp_path: Path,
) -> None:
    root, archive, fresh = tmp_path / "study", tmp_path / "results", tmp_path / "clone"
    _study_root(root)
    written = save_results(root, archive)
    files = sorted(p.relative_to(archive).as_posix() for p in archive.rglob("*") if p.is_file())
    assert files == [
        "ablations/dynamics.md",
        f"benchmarks/{RUN}.tsv",
        "fewshot/prise-metaworld-hand-insert-s0/eval/results.json",
        f"fewshot/prise-metaworld-hand-insert-s0/{SETTINGS_FILE}",
        f"fewshot/prise-metaworld-hand-insert-s0/{TIMING_FILE}",
        f"{STAGE1}/checkpoints/{STAGE1_CKPT}",  # the stage I, not the few-shot run's last.ckpt
        f"{STAGE1}/metrics.csv",
        f"{STAGE1}/skill_vocabulary_stats.json",
        f"{STAGE1}/{SETTINGS_FILE}",
    ]
    assert len(written) == len(files) and save_results(root, archive) == []  # up to date: nothing written
    # the archived stage I is the same model (weights and vocabulary), without what only resuming reads
    kept = archive / STAGE1 / "checkpoints" / STAGE1_CKPT
    assert stage1_weights_hash(kept) == stage1_weights_hash(root / STAGE1 / "checkpoints" / STAGE1_CKPT)
    slim = torch.load(kept, weights_only=True)
    assert not set(RESUME_ONLY) & set(slim) and slim["global_step"] == 8729
    assert slim["datamodule_hyper_parameters"] == {"data_dir": "data/metaworld_state"}
    assert kept.stat().st_size < (root / STAGE1 / "checkpoints" / STAGE1_CKPT).stat().st_size

    restore_results(archive, fresh)
    run = fresh / "fewshot" / "prise-metaworld-hand-insert-s0"
    assert finished(run, Job(RUN, "fit"))  # the study skips it
    assert finished(fresh / STAGE1, Job(STAGE1, "fit", pretraining=True))  # and the stage I: not retrained
    assert (fresh / STAGE1 / "checkpoints" / STAGE1_CKPT).read_bytes() == kept.read_bytes()
    assert not (fresh / "ablations").exists()  # tables are the study's to remake
    assert not (fresh / "benchmarks").exists()  # and its jobs' times


def test_a_runs_results_are_never_overwritten(tmp_path: Path) -> None:
    root, archive = tmp_path / "study", tmp_path / "results"
    _study_root(root)
    save_results(root, archive)
    archived = archive / "fewshot" / "prise-metaworld-hand-insert-s0" / "eval" / "results.json"
    archived.write_text(archived.read_text().replace('"seed": 0', '"seed": 7'))  # another result of that run
    with pytest.raises(ValueError, match="results.json differs from .*two results of one run"):
        save_results(root, archive)
    assert '"seed": 7' in archived.read_text()  # left as it was
    # a run's timing.json is a record of one run's times: kept as archived, and no error
    timing = archive / "fewshot" / "prise-metaworld-hand-insert-s0" / TIMING_FILE
    archived.write_text(archived.read_text().replace('"seed": 7', '"seed": 0'))
    (root / "fewshot" / "prise-metaworld-hand-insert-s0" / TIMING_FILE).write_text(
        '{"total": {"wall": 99.0}}'
    )
    assert save_results(root, archive) == [] and "312.5" in timing.read_text()


def test_restoring_over_an_unfinished_run_of_that_name_is_refused(tmp_path: Path) -> None:
    root, archive, fresh = tmp_path / "study", tmp_path / "results", tmp_path / "clone"
    _study_root(root)
    save_results(root, archive)
    (fresh / RUN / "checkpoints").mkdir(parents=True)  # training here
    with pytest.raises(ValueError, match="an unfinished run of the same name is there"):
        restore_results(archive, fresh)
    assert not (fresh / "fewshot" / "prise-metaworld-hand-insert-s0" / "eval").exists()


def test_the_archived_report_links_no_figure_the_archive_lacks(tmp_path: Path) -> None:
    root, archive = tmp_path / "study", tmp_path / "results"
    _study_root(root)
    (root / "report.md").write_text(
        "| method | best |\n|---|---|\n| PRISE | 50.0 |\n\n![report](report.png)\n"
    )
    (root / "report.png").write_bytes(b"\x89PNG")
    save_results(root, archive)
    text = (archive / "report.md").read_text()
    assert "| PRISE | 50.0 |" in text and "report.png" not in text and "not archived" in text
    assert not (archive / "report.png").exists()
    assert save_results(root, archive) == []  # the derived text compares equal: nothing rewritten


def test_a_rerun_beside_an_archived_run_is_archived_only_when_its_results_differ(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root, archive = tmp_path / "runs", tmp_path / "results"
    _study_root(root)
    save_results(root, archive)
    # stage I retrained beside its restored record: the new run folder is <name>-1
    rerun = root / "pretrain" / "pretrain-metaworld-mt45-s0-1"
    rerun.mkdir()
    (rerun / SETTINGS_FILE).write_text("{}")
    (rerun / "skill_vocabulary_stats.json").write_text('{"zeta": 0.4}')  # the same result
    (rerun / TIMING_FILE).write_text('{"total": {"wall": 99.0}}')
    (rerun / "metrics.csv").write_text("step,train/loss\n24,1.6510862\n")  # another training record
    _stage1_checkpoint(rerun / "checkpoints" / STAGE1_CKPT, seed=1)
    base_stage1 = archive / STAGE1 / "checkpoints" / STAGE1_CKPT
    base_stage1.unlink()  # an archive from before stage Is were kept, restored into this root
    (root / STAGE1 / "checkpoints" / STAGE1_CKPT).unlink()
    assert save_results(root, archive) == []  # one result, kept once
    assert not (archive / "pretrain" / rerun.name).exists()
    assert not base_stage1.exists()  # its training differs: not taken for the archived run's model
    # the same training record to the byte: its stage I is the archived run's, kept with it
    (rerun / "metrics.csv").write_bytes((root / STAGE1 / "metrics.csv").read_bytes())
    assert save_results(root, archive) == [base_stage1]
    assert stage1_weights_hash(base_stage1) == stage1_weights_hash(rerun / "checkpoints" / STAGE1_CKPT)
    # retrained with another thread count: another model, archived beside the first and said so
    (rerun / "skill_vocabulary_stats.json").write_text('{"zeta": 0.3}')
    written = save_results(root, archive)
    assert archive / "pretrain" / rerun.name / "skill_vocabulary_stats.json" in written
    assert "reran pretrain-metaworld-mt45-s0 with other results" in capsys.readouterr().err


def test_an_unreadable_stage_i_is_not_archived_and_the_rest_is(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root, archive = tmp_path / "study", tmp_path / "results"
    _study_root(root)
    (root / STAGE1 / "checkpoints" / STAGE1_CKPT).write_bytes(b"x" * 1000)  # truncated by a full disk
    written = save_results(root, archive)
    assert not (archive / STAGE1 / "checkpoints").exists()
    assert archive / STAGE1 / "skill_vocabulary_stats.json" in written
    assert archive / RUN / "eval" / "results.json" in written
    assert f"the stage I of {root / STAGE1} is not archived" in capsys.readouterr().err
