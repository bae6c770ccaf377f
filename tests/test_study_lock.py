"""Several `prise-study` processes share one study: a run is trained by one process at a time
(`RunLock`), a stale lock is taken over, and runs needing a seed's stage I wait for it."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import prise.study.study as study_module
from prise.study.ablation_runs import ablate
from prise.study.lock import RunBusy, RunLock, lock_path, study_processes
from prise.study.study import SCALES, Study


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_held_run_is_busy_and_a_stale_lock_is_taken_over(tmp_path: Path) -> None:
    with (
        RunLock(tmp_path, "prise-x-s0"),
        pytest.raises(
            RunBusy, match=rf"prise-x-s0: being trained by another study process \(pid {os.getpid()}"
        ),
    ):
        RunLock(tmp_path, "prise-x-s0").acquire()
    assert not lock_path(tmp_path, "prise-x-s0").exists()  # released

    lock_path(tmp_path, "prise-x-s0").write_text(str(_dead_pid()))  # a killed study's lock
    with RunLock(tmp_path, "prise-x-s0"):
        assert lock_path(tmp_path, "prise-x-s0").read_text() == str(os.getpid())


def test_a_live_child_keeps_the_run_busy_after_its_study_died(tmp_path: Path) -> None:
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock = RunLock(tmp_path, "run")
        lock.pids = [_dead_pid()]  # the study process that took it is gone...
        lock.acquire()
        lock.add_holder(child.pid)  # ...but its `prise fit` still trains
        with pytest.raises(RunBusy, match=str(child.pid)):
            RunLock(tmp_path, "run").acquire()
    finally:
        child.kill()
        child.wait()
    with RunLock(tmp_path, "run"):  # once the child is gone, the lock is stale
        pass


def test_the_study_processes_are_counted_by_their_locks(tmp_path: Path) -> None:
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert study_processes(tmp_path) == 1  # this one
        lock_path(tmp_path / "fewshot", "a-s0").parent.mkdir()
        lock_path(tmp_path / "fewshot", "a-s0").write_text(f"{other.pid} {os.getpid()}")
        lock_path(tmp_path / "fewshot", "b-s0").write_text(str(_dead_pid()))  # a killed study's
        with RunLock(tmp_path / "fewshot", "c-s0"):  # this process's own run
            assert study_processes(tmp_path) == 2
    finally:
        other.kill()
        other.wait()


def _study_process(scale, events: Path, ablation: str | None) -> None:  # type: ignore[no-untyped-def]
    """One `prise-study` process (the method table, or ``ablation`` at its non-default value)
    whose `prise fit` commands are recorded and take 0.3 s."""
    import prise.study.ablation_runs as ablation_runs

    def fake_run(cmd: list[str], log: Path | None = None, on_start=None) -> float:  # type: ignore[no-untyped-def]
        assert log is not None
        base = Path(next(a.split("=", 1)[1] for a in cmd if a.startswith("--trainer.default_root_dir=")))
        prefix = base.relative_to(scale.root).as_posix().replace("/", "-") + "-"  # logs/<base>-<run>.log
        name = log.stem[len(prefix) :]
        with events.open("a") as f:
            f.write(f"start {base.relative_to(scale.root).as_posix()}/{name} {os.getpid()}\n")
        time.sleep(0.3)
        folder = base / name
        (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
        if base.name == "pretrain":
            (folder / "checkpoints" / "prise_stage1.ckpt").write_bytes(b"")
        else:
            (folder / "finished").write_text("")
        with events.open("a") as f:
            f.write(f"end {base.relative_to(scale.root).as_posix()}/{name} {os.getpid()}\n")
        return 0.3

    real_finished = study_module._finished
    study_module._run = fake_run  # a forked process: patched for it alone
    study_module._finished = lambda f, p: real_finished(f, p) or (f / "finished").is_file()
    study_module.report = lambda folders, out, paper: (out.write_text("table"), "table")[1]
    ablation_runs.ablation_table = lambda *args, **kwargs: "table"
    study = Study(scale, seeds=[0, 1])
    study.poll_s = 0.05
    study._demos_done = lambda: True  # type: ignore[method-assign]
    if ablation:
        ablate(study, ablation, ["5"])
    else:
        study.run()


@pytest.mark.parametrize("ablation", [None, "horizon"])
def test_two_study_processes_share_the_runs_once_each(tmp_path: Path, ablation: str | None) -> None:
    scale = dataclasses.replace(
        SCALES["quickstart"], root=str(tmp_path / "study"), data_dir=str(tmp_path / "data")
    )
    events = tmp_path / "events.txt"
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_study_process, args=(scale, events, ablation)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]

    rows = [line.split() for line in events.read_text().splitlines()]
    starts = [name for kind, name, _ in rows if kind == "start"]
    study = Study(scale, seeds=[0, 1])
    if ablation:
        from prise.study.ablation_runs import ablation_plan

        planned = [r.name for r in ablation_plan(study, ablation, ["5"])]
        assert all(n.startswith("ablations/horizon-5/") for n in planned) and len(planned) == 6
        timings = json.loads((tmp_path / "study" / "ablations" / "timings.json").read_text())
        assert {k: len(v) for k, v in timings.items()} == {"horizon:pretrain": 2, "horizon:prise": 4}
    else:
        planned = [r.name for r in study.plan()[1:]]
    assert sorted(starts) == sorted(planned)  # every run once, none twice
    assert len({pid for *_, pid in rows}) == 2  # both processes trained some
    order = [(kind, name) for kind, name, _ in rows]
    under = "ablations/horizon-5/" if ablation else ""
    for seed in (0, 1):  # a seed's PRISE runs start only after its stage I ended
        stage1_end = order.index(("end", f"{under}pretrain/pretrain-metaworld-10tasks-s{seed}"))
        prise_starts = [
            i
            for i, (k, n) in enumerate(order)
            if k == "start" and n.startswith(f"{under}fewshot/prise-") and n.endswith(f"s{seed}")
        ]
        assert prise_starts and min(prise_starts) > stage1_end
    assert not list((tmp_path / "study").rglob("*.lock"))  # every lock released
    # a process left with only the other's runs stops; the table is still written, by the last
    assert (tmp_path / "study" / ("ablations/horizon.md" if ablation else "report.md")).is_file()


def test_a_process_left_with_only_held_steps_leaves_them_to_their_holders() -> None:
    from prise.study.lock import share_work

    done: list[int] = []

    def step(i: int, held: bool) -> int:
        if held:
            raise RunBusy(f"step {i}: being trained by another study process")
        done.append(i)
        return i

    steps = [lambda: step(0, False), lambda: step(1, True), lambda: step(2, False)]
    assert share_work(steps, poll_s=0.01, leave_held=True) is None
    assert done == [0, 2]  # every free step first

    # a step that is not ready (its stage I trains elsewhere) is waited for, not left
    polls = iter([None, None, 7])
    waited = share_work([lambda: step(0, False), lambda: next(polls)], poll_s=0.01, leave_held=True)
    assert waited == [0, 7]
    # without leave_held, a held step is waited for until its holder finished it
    holds = iter([True, True, False])
    assert share_work([lambda: step(3, next(holds))], poll_s=0.01) == [3]


def test_status_reads_each_runs_state_from_disk(tmp_path: Path) -> None:
    from prise.study.progress import PlannedRun
    from prise.study.status import status_table

    base = tmp_path / "fewshot"
    (base / "stopped-s0" / "checkpoints").mkdir(parents=True)
    (base / "stopped-s0" / "checkpoints" / "last.ckpt").write_bytes(b"")
    plan = [PlannedRun("prise", "fewshot/done-s0", done=True), PlannedRun("prise", "fewshot/stopped-s0"),
            PlannedRun("prise", "fewshot/busy-s0"), PlannedRun("prise", "fewshot/new-s0")]  # fmt: skip
    with RunLock(base, "busy-s0"):
        text = status_table(tmp_path, plan)
    assert f"| fewshot/busy-s0 | training (pid {os.getpid()}) |" in text
    assert "| fewshot/stopped-s0 | stopped (resumes from last.ckpt) |" in text
    assert "| fewshot/done-s0 | finished |" in text and "| fewshot/new-s0 | not started |" in text
    assert text.startswith(f"{tmp_path}: 4 runs: 1 finished, 1 stopped, 1 training, 1 not started")


def test_status_adds_up_each_phases_wall_time(tmp_path: Path) -> None:
    from prise.study.progress import PlannedRun
    from prise.study.status import phase_times

    (tmp_path / "timings.json").write_text(json.dumps({"prise": [60.0, 120.0]}))
    plan = [PlannedRun("pretrain", "pretrain/p-s0", done=True), PlannedRun("pretrain", "pretrain/p-s1"),
            *(PlannedRun("prise", f"fewshot/prise-s{i}", done=i < 3) for i in range(4))]  # fmt: skip
    text = phase_times(tmp_path, plan, {"pretrain": 600.0})
    # prise: its two recorded runs as measured, a third (resumed, so unrecorded) at their median
    assert "| prise | 3 / 4 | 2 | 1 min 30 s | 4 min 30 s |" in text
    # pretrain: no record of its own, so the expected figure, marked
    assert "| pretrain | 1 / 2 | 0 | 10 min 00 s* | 10 min 00 s |" in text
    assert "total 14 min 30 s" in text and "* not timed here yet" in text


def test_status_of_some_seeds_counts_only_their_runs_times(tmp_path: Path) -> None:
    """Times are kept per run, so a plan of seed 0 alone does not add up seed 1's runs; times of
    the earlier format (no run named) count for the plan's finished runs without a time."""
    from prise.study.progress import PlannedRun, StudyProgress
    from prise.study.status import phase_times

    (tmp_path / "timings.json").write_text(json.dumps({"act": {"fewshot/act-s0": 100.0, "fewshot/act-s1": 300.0},
                                                       "prise": [50.0, 70.0, 90.0]}))  # fmt: skip
    seed0 = [
        PlannedRun("act", "fewshot/act-s0", done=True),
        PlannedRun("prise", "fewshot/prise-s0", done=True),
    ]
    text = phase_times(tmp_path, seed0, {})
    assert "| act | 1 / 1 | 1 | 3 min 20 s | 1 min 40 s |" in text  # its own 100 s; median over both seeds
    assert "| prise | 1 / 1 | 1 | 1 min 10 s | 50 s |" in text  # one unattributed time for its one run
    assert "total 2 min 30 s" in text
    # a new time is written under its run's name, beside the earlier format's placeholders
    progress = StudyProgress([PlannedRun("prise", "fewshot/prise-s1")], tmp_path, {})
    progress.finished("fewshot/prise-s1", 80.0, resumed=False)
    assert json.loads((tmp_path / "timings.json").read_text())["prise"] == {
        "#1": 50.0, "#2": 70.0, "#3": 90.0, "fewshot/prise-s1": 80.0
    }  # fmt: skip
