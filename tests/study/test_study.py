"""`prise-study` on Snakemake: the plan's jobs run once each, a second start trains nothing, a study
killed mid-run resumes only what is unfinished, two studies never train the same run, a changed
setting reruns what it changes, a dry run lists every planned run, a summary while the study runs
reads its folders, and a restored archive trains nothing. Runs are `prise fit`'s stand-in
(tests/study/fake_fit.py); Snakemake and the job runner are the real ones."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from filelock import FileLock

from prise.cli.study import build_parser, main, plan_of
from prise.core.suites import DEMO_SUFFIX, HELDOUT5, LIBERO10_FEWSHOT8, METAWORLD_SUITES
from prise.experiments.plan import Plan
from prise.experiments.scales import QUICKSTART_PRETRAIN_TASKS, SCALES
from prise.study.engine import StudyBusy, run
from prise.study.job import finished
from prise.study.layout import DRAINED, drain_file

ROOT = Path(__file__).parents[2]
FAKE = ROOT / "tests" / "study" / "fake_fit.py"
QUICKSTART_RUNS = 1 + 2 * 2  # stage I, then PRISE and BC on two held-out tasks (seed 0)


def _demos(folder: Path, tasks: list[str]) -> Path:
    """Demo files where the study looks (their contents are the stand-in's business)."""
    folder.mkdir(parents=True, exist_ok=True)
    for task in tasks:
        (folder / f"{task}{DEMO_SUFFIX}").write_bytes(b"")
    return folder


def _plan(tmp_path: Path, *argv: str, scale: str = "quickstart") -> Plan:
    tasks = [*QUICKSTART_PRETRAIN_TASKS, *SCALES["quickstart"].fewshot_tasks]
    data = _demos(tmp_path / "data", tasks)
    where = ["--root", str(tmp_path / "runs"), "--data_dir", str(data)]
    args = build_parser().parse_args([scale, *where, *argv])
    plan = plan_of(args, ROOT)
    plan.commands = {
        "fit": [sys.executable, str(FAKE)],
        "data": [sys.executable, "-c", "raise SystemExit(3)"],
    }
    return plan


def _calls(record: Path) -> list[dict]:
    return [json.loads(line) for line in record.read_text().splitlines()] if record.is_file() else []


@pytest.fixture
def record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "calls.jsonl"
    monkeypatch.setenv("FAKE_FIT_RECORD", str(path))
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the stand-in imports prise; `tests` for nothing else
    return path


def _start(plan: Plan, tmp_path: Path, processes: int = 1) -> subprocess.Popen:
    """The study in a process group of its own (so a test can kill all of it, as a lost session does)."""
    (tmp_path / "plan-in.json").write_text(plan.to_json())
    code = (
        "import sys; from pathlib import Path; from prise.experiments.plan import Plan; "
        "from prise.study.engine import run; "
        f"sys.exit(run(Plan.from_json(Path({str(tmp_path / 'plan-in.json')!r}).read_text()), {processes}))"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _wait_for(predicate, seconds: float = 120.0) -> None:
    end = time.time() + seconds
    while not predicate():
        assert time.time() < end, "timed out"
        time.sleep(0.2)


@pytest.mark.slow
def test_each_run_trains_once_and_a_second_start_trains_nothing(
    tmp_path: Path, record: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _plan(tmp_path)
    assert run(plan, processes=2) == 0
    calls = _calls(record)
    assert len(calls) == QUICKSTART_RUNS and len({c["run"] for c in calls}) == QUICKSTART_RUNS
    order = [c["run"] for c in calls]
    first_prise = min(i for i, run in enumerate(order) if run.startswith("prise-"))
    assert order.index("pretrain-metaworld-10tasks-s0") < first_prise  # PRISE's runs need it (BC's do not)
    stage1 = (
        tmp_path / "runs" / "pretrain" / "pretrain-metaworld-10tasks-s0" / "checkpoints" / "prise_stage1.ckpt"
    )
    prise = next(c for c in calls if c["run"].startswith("prise-"))
    assert f"--model.init_args.pretrained={stage1}" in prise["args"]
    report = (tmp_path / "runs" / "report.md").read_text()
    assert "PRISE" in report and "BC scratch" in report
    written = (tmp_path / "runs" / "report.md").stat().st_mtime_ns
    assert run(plan, processes=2) == 0
    assert len(_calls(record)) == QUICKSTART_RUNS  # nothing trained again
    assert (
        tmp_path / "runs" / "report.md"
    ).stat().st_mtime_ns > written  # the report is remade from the runs
    benchmarks = list((tmp_path / "runs" / ".study" / "benchmarks").rglob("*.tsv"))
    assert len(benchmarks) >= QUICKSTART_RUNS  # Snakemake timed every job
    capsys.readouterr()
    assert run(plan, args=["--summary"], capture=True) == 0  # what `prise-study --status` shows
    out = capsys.readouterr().out
    rows = [line.split("\t") for line in out.splitlines() if line.startswith(".study/")]
    state = {row[0].removeprefix(".study/done/").removesuffix(".done"): row[4] for row in rows}
    assert list(state) == [job.id for job in plan.jobs]  # every job, in the plan's order
    assert {s for j, s in state.items() if not j.startswith("tables/")} == {"finished"}
    # and the wall time by phase, from Snakemake's benchmark files (the demos were there already)
    assert (
        "| pretrain | 1 / 1 | 1 |" in out
        and "| prise | 2 / 2 | 2 |" in out
        and "| demos | 2 / 2 | 0 |" in out
    )
    # and inside the runs, from their timing.json: wall, phases by column, env and train steps
    phases = ["0.0", "0.0", "2.0", "0.0", "0.0", "1.0", *["0.0"] * 6]  # RUN_COLUMNS' order
    row = "| prise | 2 | 3 | " + " | ".join(phases) + " | 90 | 10 |"
    assert row in out
    # while another prise-study holds the study, --status reads the run folders and writes nothing
    plan_file = tmp_path / "runs" / ".study" / "plan.json"
    written = plan_file.stat().st_mtime_ns
    with FileLock(tmp_path / "runs" / ".study.lock"):
        with pytest.raises(StudyBusy):
            run(plan)
        assert run(plan, args=["--summary"], capture=True) == 0
    busy = capsys.readouterr().out
    assert "a prise-study runs this study now" in busy and ".study/done/" not in busy
    assert "| pretrain | 1 / 1 | 1 |" in busy and "| prise | 2 / 2 | 2 |" in busy and row in busy
    assert plan_file.stat().st_mtime_ns == written


@pytest.mark.slow
def test_a_killed_study_resumes_only_what_is_unfinished(
    tmp_path: Path, record: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plan = _plan(tmp_path)
    monkeypatch.setenv("FAKE_FIT_SECONDS", "2")
    study = _start(plan, tmp_path)
    _wait_for(lambda: len(_calls(record)) >= 3)  # stage I done, one run done, the next one training
    os.killpg(study.pid, signal.SIGKILL)  # everything: Snakemake, the job, the run
    study.wait()
    before = _calls(record)
    killed = before[-1]["run"]
    monkeypatch.setenv("FAKE_FIT_SECONDS", "0")
    assert run(plan) == 0  # Snakemake's stale lock is lifted: no other prise-study holds the root
    after = _calls(record)[len(before) :]
    finished = {c["run"] for c in before[:-1]}  # one run at a time: all but the last had finished
    assert not finished & {c["run"] for c in after}  # none of them is trained again
    assert [c["resumed"] for c in after if c["run"] == killed] == [True]  # resumed from its last.ckpt
    assert all(not c["resumed"] for c in after if c["run"] != killed)
    assert len({c["run"] for c in before + after}) == len(before) - 1 + len(after) == QUICKSTART_RUNS


def test_a_failed_run_stops_no_other_run(
    tmp_path: Path, record: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a study runs unattended for days: one failed run must not leave the others unstarted (one at a
    # time, Snakemake starts this BC run first, and without --keep-going started nothing after it)
    plan = _plan(tmp_path)
    runs = {j.id.split("/")[-1] for j in plan.jobs if j.id.startswith(("fewshot/", "pretrain/"))}
    failing = "bc_scratch-metaworld-pick-place-wall-s0"
    assert failing in runs and len(runs) == QUICKSTART_RUNS
    monkeypatch.setenv("FAKE_FIT_FAIL", failing)
    assert run(plan) != 0
    assert {c["run"] for c in _calls(record)} == runs  # every other run was trained
    before = len(_calls(record))
    monkeypatch.delenv("FAKE_FIT_FAIL")
    assert run(plan) == 0  # the next start trains what failed, and only that
    assert [c["run"] for c in _calls(record)[before:]] == [failing]


@pytest.mark.slow
def test_two_studies_never_train_the_same_run(
    tmp_path: Path, record: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plan = _plan(tmp_path)
    monkeypatch.setenv("FAKE_FIT_SECONDS", "1")
    first = _start(plan, tmp_path)
    _wait_for(lambda: len(_calls(record)) >= 1)
    with pytest.raises(StudyBusy, match="another prise-study runs this study now"):
        run(plan)
    assert first.wait(timeout=120) == 0
    assert len(_calls(record)) == QUICKSTART_RUNS  # each run once, by the first study


@pytest.mark.slow
def test_a_drained_study_finishes_its_running_run_and_starts_no_other(
    tmp_path: Path, record: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _plan(tmp_path)
    where = ["--root", str(tmp_path / "runs"), "--data_dir", str(tmp_path / "data")]
    assert main(["quickstart", *where, "--drain"], ROOT) == 0  # no study runs: nothing written
    assert "nothing to drain" in capsys.readouterr().out and not drain_file(plan.root).exists()
    monkeypatch.setenv("FAKE_FIT_SECONDS", "3")
    study = _start(plan, tmp_path)
    _wait_for(lambda: len(_calls(record)) >= 2)  # stage I done, the first few-shot run training
    assert main(["quickstart", *where, "--drain"], ROOT) == 0
    assert "draining" in capsys.readouterr().out and drain_file(plan.root).is_file()
    assert study.wait(timeout=120) == DRAINED
    calls = _calls(record)
    assert len(calls) == 2  # nothing started after the drain
    # the run that was training: a few-shot run or, where Snakemake started one that needs no stage
    # I first (BC from scratch), the stage I
    running = Path(calls[1]["root"]) / calls[1]["run"]
    assert finished(running, plan[f"{running.parent.name}/{running.name}"])  # ran to its end, not killed
    monkeypatch.setenv("FAKE_FIT_SECONDS", "0")
    assert run(plan, threads=1) == 0  # the next start lifts the drain and does the rest, resuming nothing
    assert not drain_file(plan.root).exists()
    after = _calls(record)[2:]
    assert len(after) == QUICKSTART_RUNS - 2 and not any(c["resumed"] for c in after)
    # one run at a time gets all the cores as threads, unless told how many (--threads)
    assert {c["threads"] for c in calls} == {str(os.cpu_count())} and {c["threads"] for c in after} == {"1"}
    assert not {c["run"] for c in calls} & {c["run"] for c in after}


@pytest.mark.slow
def test_a_changed_setting_reruns_the_runs_it_changes(tmp_path: Path, record: Path) -> None:
    plan = _plan(tmp_path)
    assert run(plan) == 0
    plan.extra = {"fewshot": ["--trainer.max_steps=7"]}  # a new step budget for the few-shot runs
    assert run(plan) == 0
    first, again = _calls(record)[:QUICKSTART_RUNS], _calls(record)[QUICKSTART_RUNS:]
    assert sorted(c["run"] for c in again) == sorted(c["run"] for c in first if c["root"].endswith("fewshot"))
    assert all("--trainer.max_steps=7" in c["args"] and not c["resumed"] for c in again)
    superseded = sorted(
        p.name.rsplit("-", 2)[0] for p in (tmp_path / "runs" / ".superseded" / "fewshot").iterdir()
    )
    assert superseded == sorted(c["run"] for c in again)  # the old runs moved aside, not overwritten


def test_the_dry_runs_list_every_planned_run(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    data = _demos(tmp_path / "data", [*METAWORLD_SUITES["mt45"], *HELDOUT5])
    seeds = ["--seeds", "0", "1", "2", "3"]
    where = ["--root", str(tmp_path / "cpu"), "--data_dir", str(data)]
    assert main(["cpu", *seeds, *where, "--dry_run"], ROOT) == 0
    out = capfd.readouterr().out
    planned = {line.split("job=", 1)[1].strip() for line in out.splitlines() if "wildcards: job=" in line}
    runs = {
        f"fewshot/{m}-metaworld-{t.removesuffix('-v3')}-s{s}"
        for m in ("bc_scratch", "bc_pretrained", "act", "act_pretrained", "prise_nobpe", "prise")
        for t in HELDOUT5
        for s in range(4)
    }
    assert len(runs) == 120 and runs <= planned
    assert {f"pretrain/pretrain-metaworld-mt45-s{s}" for s in range(4)} <= planned
    # the demos are there; the tables: the report and the stage-I curve
    assert {"tables/report", "tables/stage1-epochs"} <= planned and len(planned) == 120 + 4 + 2
    assert not (tmp_path / "cpu" / "fewshot").exists()  # a dry run trains nothing

    libero = tmp_path / "libero"
    _demos(libero / "libero_90", ["KITCHEN_SCENE1_open_the_drawer"])
    _demos(libero / "libero_10", list(LIBERO10_FEWSHOT8))
    where = ["--root", str(tmp_path / "lib"), "--data_dir", str(libero)]
    assert main(["libero", *seeds, *where, "--dry_run"], ROOT) == 0
    out = capfd.readouterr().out
    planned = {line.split("job=", 1)[1].strip() for line in out.splitlines() if "wildcards: job=" in line}
    per_seed = 1 + 3 + 8 * 6  # stage I, LIBERO-90 multitask (PRISE, ACT, BC), LIBERO-LONG 5-shot
    assert len(planned) == 4 * per_seed + 2  # and the two reports
    assert {"tables/report_libero90", "tables/report_libero10"} <= planned


def test_a_restored_archive_of_the_earlier_protocol_is_not_taken_for_todays(tmp_path: Path) -> None:
    """The committed horizon ablation (results/cpu_earlier, 2 seeds x 3 values x 5 tasks) ran before issue
    32's protocol (test episodes, each seed's own 5 demos, pi over the demos' tokens, the authors'
    stage-I loss): restored into a fresh root, every run is found with other settings, so none
    counts as done and a start would train them anew, the restored ones moved aside, never over."""
    archive = shutil.copytree(ROOT / "results" / "cpu_earlier", tmp_path / "archive")
    args = build_parser().parse_args(
        [
            "cpu",
            "--ablation",
            "horizon",
            "--seeds",
            "0",
            "1",
            "--root",
            str(tmp_path / "runs"),
            "--results",
            str(archive),
        ]
    )
    plan = plan_of(args, ROOT)
    from prise.study.archive import restore_results
    from prise.study.engine import find_done

    restored = restore_results(plan.archive, plan.root)
    runs = [j.id for j in plan.jobs if j.kind == "fit"]
    assert len([j for j in runs if j.startswith(("fewshot/", "ablations/horizon-"))]) >= 30
    assert {f.parent for f in restored if f.name == "results.json"}  # the archive's results are there
    assert not set(runs) & set(find_done(plan))  # but none is today's protocol
