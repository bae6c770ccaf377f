"""`prise-study ... --status`: where a long study stands, read from disk, with nothing started.

One row per planned run: finished, training (its lock's process is alive), stopped (a checkpoint
to resume from) or not started, with the evaluations so far and their best and final mean
success. Safe to run while study processes train: it only reads.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from prise.eval.results import RESULTS_FILE, ResultsError, ResultsFile
from prise.study_lock import live_holders, lock_path
from prise.study_progress import PlannedRun
from prise.tracking.run_naming import run_folder


def run_state(root: Path, planned: PlannedRun) -> tuple[str, str]:
    """``(state, detail)`` of a planned run: finished / training / stopped / not started, and its
    evaluations so far (few-shot runs)."""
    if planned.name == "demos":
        return ("finished" if planned.done else "not started"), ""
    experiment, name = planned.name.split("/", 1)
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


def status_table(root: Path, plan: list[PlannedRun]) -> str:
    """A markdown table of every planned run's state, and a count per state."""
    lines = ["| run | state | evaluations |", "|---|---|---|"]
    counts: Counter[str] = Counter()
    for planned in plan:
        state, detail = run_state(root, planned)
        counts[state.split(" (")[0]] += 1
        lines.append(f"| {planned.name} | {state} | {detail} |")
    summary = ", ".join(f"{n} {state}" for state, n in counts.most_common())
    return "\n".join([f"{root}: {len(plan)} runs: {summary}", "", *lines])
