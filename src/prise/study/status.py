"""`prise-study ... --status`: where a long study stands, read from disk, with nothing started.

One row per planned run: finished, training (its lock's process is alive), stopped (a checkpoint
to resume from) or not started, with the evaluations so far and their best and final mean
success. Safe to run while study processes train: it only reads. Below it, the wall time of each phase
(demos, stage I + II, each method) from the study's ``timings.json``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from pathlib import Path

from prise.eval.results import RESULTS_FILE, ResultsError, ResultsFile
from prise.study.lock import live_holders, lock_path
from prise.study.progress import PlannedRun, StudyProgress, duration
from prise.training.tracking.run_naming import run_folder


def run_state(root: Path, planned: PlannedRun) -> tuple[str, str]:
    """``(state, detail)`` of a planned run: finished / training / stopped / not started, and its
    evaluations so far (few-shot runs)."""
    if planned.name == "demos":
        return ("finished" if planned.done else "not started"), ""
    experiment, name = planned.name.rsplit("/", 1)  # an ablation's: ablations/<name>-<value>/fewshot/...
    folder = run_folder(root / experiment, name, resume=True)
    detail = ""
    try:
        results = ResultsFile.read(folder / "eval" / RESULTS_FILE)
        if results.training_evaluations():
            evals = results.training_evaluations()
            detail = (f"{len(evals)} evaluations to step {evals[-1].step}, best "
                      f"{100 * results.best().mean_success:.1f} / final {100 * results.final().mean_success:.1f}")  # fmt: skip
    except ResultsError:
        pass
    live = live_holders(lock_path(root / experiment, name))
    if planned.done:
        state = "finished"
    elif live:
        state = f"training (pid {', '.join(map(str, live))})"
    elif (folder / "checkpoints" / "last.ckpt").is_file():
        state = "stopped (resumes from last.ckpt)"
    else:
        state = "not started"
    return state, detail


def status_table(
    root: Path,
    plan: list[PlannedRun],
    timings: Path | None = None,
    expected_s: Mapping[str, float] | None = None,
) -> str:
    """A markdown table of every planned run's state, a count per state, and the wall time by
    phase (`phase_times`; ``timings``: the folder of the plan's ``timings.json``, default ``root``)."""
    lines = ["| run | state | evaluations |", "|---|---|---|"]
    counts: Counter[str] = Counter()
    for planned in plan:
        state, detail = run_state(root, planned)
        counts[state.split(" (")[0]] += 1
        lines.append(f"| {planned.name} | {state} | {detail} |")
    summary = ", ".join(f"{n} {state}" for state, n in counts.most_common())
    times = phase_times(timings or root, plan, expected_s or {})
    return "\n".join([f"{root}: {len(plan)} runs: {summary}", "", *lines, "", times])


def phase_times(root: Path, plan: list[PlannedRun], expected_s: Mapping[str, float]) -> str:
    """Wall time per phase (a run kind: ``demos``, ``pretrain``, a method) of the finished runs.

    A resumed run's time is not recorded (`StudyProgress`): a phase's total counts the plan's
    recorded runs as measured (`StudyProgress.timed`) and each finished run without a record at
    the phase's median, or, with none, at ``expected_s`` (marked ``*``).
    """
    progress = StudyProgress(plan, root, expected_s)
    lines = ["| phase | runs finished / planned | runs timed | median per run | total (finished runs) |",
             "|---|---|---|---|---|"]  # fmt: skip
    total, marked = 0.0, False
    for key in dict.fromkeys(r.key for r in plan):
        runs = [r for r in plan if r.key == key]
        finished = sum(r.done for r in runs)
        timed = progress.timed(key)  # this plan's runs' own times, not other seeds' of the kind
        per_run = progress.expected(key)
        phase = sum(timed) + (per_run or 0.0) * max(finished - len(timed), 0)
        total += phase
        mark = "" if progress.timings.get(key) or per_run is None else "*"
        marked = marked or (bool(mark) and finished > 0)
        lines.append(f"| {key} | {finished} / {len(runs)} | {len(timed)} | "
                     f"{duration(per_run) + mark if per_run is not None else '-'} | {duration(phase)} |")  # fmt: skip
    return "\n".join([
        "Wall time by phase (a run per process, one thread each; with several study processes side",
        f"by side the elapsed time is about the total over their number): total {duration(total)}.",
        "", *lines, *(["", "\\* not timed here yet: the expected figure (the scale's measurement; for an ablation, the main study's median)"] if marked else []),
    ])  # fmt: skip
