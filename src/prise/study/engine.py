"""A study's plan run by Snakemake (https://snakemake.readthedocs.io): the engine skips finished
outputs, runs N jobs at once, locks its working directory, reruns a job whose settings changed,
has a dry run (``-n``) and a summary (``--summary``), and runs on clusters through its executor
plugins (SLURM: ``snakemake-executor-plugin-slurm``, ``--executor slurm``).

What is ours: the plan (`prise.experiments.plan`), one job's work (`prise.study.job`), and this
front, which before each start restores the archive into the root, marks the jobs whose runs are
finished with today's settings (so a restored run counts as done, and a stage I whose runs are
all restored is not rebuilt), and holds a lock on the root for as long as Snakemake runs (so a
lock a killed Snakemake left behind is known to be stale and is lifted).

    <root>/.study/plan.json          the plan Snakemake reads
    <root>/.study/done/<job>.done    a finished job's marker (Snakemake's outputs)
    <root>/.study/benchmarks/<job>.tsv   its wall time and memory (Snakemake's benchmark)
    <root>/.snakemake/               Snakemake's own state (metadata, locks, logs)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from filelock import FileLock, Timeout

from prise.core.atomic_write import write_text_atomic
from prise.data.task_files import resolve_task_files
from prise.experiments.plan import Job, Plan
from prise.study.job import is_done, marker, settings, stage1_checkpoint
from prise.study.layout import DRAINED, MARKERS, drain_file
from prise.study.wall_time import run_phase_table, wall_time_table

SNAKEFILE = Path(__file__).with_name("Snakefile")


class StudyBusy(RuntimeError):
    """Another `prise-study` runs this study now."""


def request_drain(root: Path) -> bool:
    """Tell the study running in ``root`` to start no new job: Snakemake lets the running ones
    finish (their runs end at their last step, not killed midway), then ends. False, and nothing
    written, when no `prise-study` runs there."""
    if not root.is_dir():
        return False
    lock = FileLock(root / ".study.lock")
    try:
        lock.acquire(timeout=0)
    except Timeout:
        write_text_atomic(drain_file(root), f"drain requested {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        return True
    lock.release()
    return False


def job_settings(plan: Plan, job: Job) -> str:
    """What a job runs with, as one string (Snakemake's params: a change reruns the job)."""
    if job.kind == "fit":
        return json.dumps(settings(plan, job), sort_keys=True, default=str)
    return json.dumps({"args": job.args, "table": job.table}, sort_keys=True)


def targets(plan: Plan) -> list[str]:
    """The jobs a start aims at: every table, and what they need, through the jobs not yet done."""
    jobs, done = {j.id: j for j in plan.jobs}, set(plan.done)
    seen, todo = set(), [j.id for j in plan.jobs if j.kind == "table"]
    while todo:
        job_id = todo.pop()
        if job_id not in seen:
            seen.add(job_id)
            todo += [] if job_id in done else list(jobs[job_id].needs)
    return [j.id for j in plan.jobs if j.id in seen]


def _demos_done(plan: Plan, job: Job) -> bool:
    tasks = list(job.args[job.args.index("--tasks") + 1 : job.args.index("--demos")])
    out = job.args[job.args.index("--out") + 1]
    try:
        return all(f.is_file() for f in resolve_task_files(tasks, plan.cwd / out))
    except (FileNotFoundError, ValueError):
        return False


def find_done(plan: Plan) -> list[str]:
    """Ids of the jobs whose work is there: runs finished with today's settings, vocabularies
    built, demos complete. Tables are never done: each start remakes them from the runs."""
    done = []
    for job in plan.jobs:
        if job.kind == "fit":
            ok = is_done(plan, job)
        elif job.kind == "tokenize":
            ok = stage1_checkpoint(plan, job.id).is_file()
        elif job.kind == "demos":
            ok = _demos_done(plan, job)
        else:
            ok = False
        if ok:
            done.append(job.id)
    return done


def prepare(plan: Plan) -> Path:
    """Mark what is done (and unmark what is not), write the plan; returns the plan's file."""
    plan.done = find_done(plan)
    for job in plan.jobs:
        path = marker(plan, job.id)
        if job.id in plan.done and not path.is_file():
            write_text_atomic(path, "found finished\n")
        elif job.id not in plan.done and path.is_file():
            path.unlink()  # a run moved away, a setting changed, a table to remake
    return write_text_atomic(plan.root / ".study" / "plan.json", plan.to_json())


def snakemake_command(
    plan_file: Path, root: Path, processes: int, args: Sequence[str] = (), threads: int | None = None
) -> list[str]:
    """The Snakemake command line of a study: ``processes`` runs at once, each with ``threads``
    threads, by default its share of this machine's cores (Snakemake sets ``OMP_NUM_THREADS`` to
    it; one run alone uses them all, as `prise fit` does); ``args``: Snakemake's own options."""
    threads = threads or max(1, (os.cpu_count() or 1) // processes)
    return [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(SNAKEFILE),
        "--directory",
        str(root),
        "--config",
        f"plan={plan_file}",
        f"python={sys.executable}",
        f"threads={threads}",
        "--cores",
        str(threads * processes),
        "--rerun-incomplete",
        "--keep-going",  # a failed run stops only what needs it; the study still ends non-zero
        "--rerun-triggers",
        "mtime",
        "params",
        "--printshellcmds",
        "--nocolor",
        *args,
    ]


def complete_summary(text: str, plan: Plan) -> str:
    """Snakemake's ``--summary`` with every job of the plan, in the plan's order. A finished job
    has no inputs (so that what it was made from is never rebuilt), which Snakemake reads as "set
    of input files changed", and jobs only finished ones needed are not in its DAG: both are
    ``finished`` here."""
    lines = text.splitlines()
    head = next((i for i, line in enumerate(lines) if line.startswith("output_file\t")), None)
    if head is None:
        return text
    columns = lines[head].split("\t")
    status, action = columns.index("status"), columns.index("plan")
    rows: dict[str, list[str]] = {}
    end = head + 1
    while end < len(lines) and len(cells := lines[end].split("\t")) == len(columns):
        rows[cells[0].removeprefix(f"{MARKERS}/").removesuffix(".done")] = cells
        end += 1
    for job_id in plan.done:
        cells = rows.setdefault(job_id, [f"{MARKERS}/{job_id}.done", *["-"] * (len(columns) - 1)])
        cells[status], cells[action] = "finished", "no update"
    order = {job.id: i for i, job in enumerate(plan.jobs)}
    body = ["\t".join(rows[j]) for j in sorted(rows, key=lambda j: order.get(j, len(order)))]
    return "\n".join([*lines[:head], lines[head], *body, *lines[end:]]) + "\n"


def progress_while_busy(plan: Plan) -> str:
    """What a running study has finished, read from its run folders alone: Snakemake's summary
    needs the lock the running study holds, and nothing here writes to the root (its plan file and
    markers are the running Snakemake's)."""
    plan.done = find_done(plan)
    return (
        f"{plan.root}: a prise-study runs this study now; Snakemake's summary waits for its lock, "
        "so this is what the run folders say.\n\nwall time by phase:\n\n"
        + wall_time_table(plan)
        + "\ninside the runs, median seconds per run (timing.json):\n\n"
        + run_phase_table(plan, Path.cwd())
    )


def run(
    plan: Plan,
    processes: int = 1,
    args: Sequence[str] = (),
    capture: bool = False,
    threads: int | None = None,
) -> int:
    """Prepare the plan and run Snakemake on it, ``processes`` runs at once (``args``: its own
    options, e.g. ``-n``); returns its exit status. ``capture``: print Snakemake's output from
    this process (a dry run's, a summary's: so that ``| head`` ends this process quietly).
    ``threads``: per run (default: the cores / ``processes``). A study drained while it ran
    (`request_drain`) returns `DRAINED`; the next start lifts the drain. Raises `StudyBusy` while
    another `prise-study` runs this study, except for a summary, which then reads the run folders
    (`progress_while_busy`)."""
    plan.root.mkdir(parents=True, exist_ok=True)
    lock = FileLock(plan.root / ".study.lock")
    try:
        lock.acquire(timeout=0)
    except Timeout as err:
        if capture and "--summary" in args:
            print(progress_while_busy(plan), end="", flush=True)
            return 0
        raise StudyBusy(
            f"{plan.root}: another prise-study runs this study now (lock {lock.lock_file}); "
            "wait for it, or give this one another root"
        ) from err
    try:
        drain = drain_file(plan.root)
        if not capture and drain.is_file():  # the drained study is over: this start goes on
            drain.unlink()
            print(f"{plan.root}: lifted the drain of the last start ({drain})", flush=True)
        plan_file = prepare(plan)
        base = snakemake_command(plan_file, plan.root, processes, threads=threads)
        # we hold the root's lock, so a Snakemake lock in it is one a killed Snakemake left behind
        subprocess.run([*base, "--unlock"], capture_output=True, check=False)
        if not capture:
            code = subprocess.run([*base, *args], check=False).returncode
            return DRAINED if code != 0 and drain.is_file() else code
        done = subprocess.run([*base, *args], check=False, capture_output=True, text=True)
        out = done.stdout
        if "--summary" in args:
            out = complete_summary(out, plan) + "\nwall time by phase:\n\n" + wall_time_table(plan)
            out += "\ninside the runs, median seconds per run (timing.json):\n\n" + run_phase_table(
                plan, Path.cwd()
            )
        print(out + done.stderr, end="", flush=True)
        return done.returncode
    finally:
        lock.release()
