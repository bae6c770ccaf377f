"""One job of a study's plan, as Snakemake runs it: ``python -m prise.study.job PLAN.json JOB_ID``.

A ``fit`` job is one ``prise fit``: skipped when its run folder holds a finished run with the
settings it would run now, resumed from ``last.ckpt`` when it stopped, and otherwise trained
fresh; a finished run with *other* settings is moved aside to ``<root>/.superseded/`` (never
overwritten) and trained again. A finished run records its settings (``study_settings.json``)
and is copied into the plan's archive. The job's last act is its marker file
(``<root>/.study/done/<id>``): Snakemake's output, written only when the job's work is done.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from prise.core.atomic_write import write_text_atomic
from prise.eval.results import RESULTS_FILE, ResultsError, ResultsFile
from prise.experiments.choices import choice_finished
from prise.experiments.plan import STAGE1, Job, Plan
from prise.experiments.settings import run_settings, settings_changes, write_settings
from prise.study.layout import drain_file, folder_of, marker, stage1_checkpoint, stage1_file


def finished(folder: Path, job: Job) -> bool:
    """A stage-I run with its checkpoint, a choice's run with its metric logged at its last step,
    any other with a finished ``results.json``."""
    if job.metric is not None:
        return choice_finished(folder, *job.metric)
    if job.pretraining:
        return stage1_file(folder).is_file()
    try:
        return ResultsFile.read(folder / "eval" / RESULTS_FILE).finished
    except ResultsError:
        return False


def fit_args(plan: Plan, job: Job, resolve: bool = True) -> list[str]:
    """The job's ``prise fit`` arguments: its root, the plan's extras, and ``{stage1}`` resolved
    (left as it is with ``resolve=False``: the settings a run is compared by)."""
    experiment = Path(job.id).parent
    args = [
        *job.args,
        f"--trainer.default_root_dir={plan.root / experiment}",
        *plan.extra.get(experiment.name, []),
    ]
    if resolve and job.stage1_of is not None:
        args = [a.replace(STAGE1, str(stage1_checkpoint(plan, job.stage1_of))) for a in args]
    return args


def settings(plan: Plan, job: Job) -> dict:
    """What a run is compared by (the config chain and overrides; ``{stage1}`` stands for the
    checkpoint of the job it names, itself part of the plan)."""
    return run_settings(plan.cwd / job.args[1], fit_args(plan, job, resolve=False)[2:])  # after --config X


def is_done(plan: Plan, job: Job) -> bool:
    """Whether a fit job's run is finished with the settings it would run now."""
    folder = folder_of(plan, job.id)
    return folder.is_dir() and finished(folder, job) and not settings_changes(folder, settings(plan, job))


def _call(cmd: list[str], cwd: Path, log: Path, folder: Path | None = None) -> None:
    """Run ``cmd`` with its output appended to ``log``; ``PRISE_STUDY_FOLDER`` tells it the run
    folder the study expects (a wrapper's business; `prise fit` finds the same one itself)."""
    print("$ " + " ".join(cmd), flush=True)
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, **({"PRISE_STUDY_FOLDER": str(folder)} if folder else {})}
    with log.open("a") as out:
        code = subprocess.call(cmd, cwd=cwd, stdout=out, stderr=subprocess.STDOUT, env=env)
    if code != 0:
        raise SystemExit(f"{' '.join(cmd[:5])} ... failed with exit code {code}; its output is in {log}")


def run_fit(plan: Plan, job: Job) -> None:
    drain = drain_file(plan.root)
    if drain.is_file():  # the job fails; Snakemake lets the running ones finish, then ends
        raise SystemExit(
            f"{job.id}: not started: the study is draining ({drain}); start prise-study again to go on"
        )
    folder = folder_of(plan, job.id)
    wanted = settings(plan, job)
    if folder.is_dir() and finished(folder, job):
        if not (changes := settings_changes(folder, wanted)):
            print(f"skip (finished): {folder}", flush=True)
            return
        aside = plan.root / ".superseded" / f"{job.id}-{time.strftime('%Y%m%d-%H%M%S')}"
        aside.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(folder, aside)
        print(
            f"{folder}: finished with other settings ({'; '.join(changes)}); moved to {aside}, training anew"
        )
    folder = folder_of(plan, job.id)
    cmd = [*plan.commands["fit"], *fit_args(plan, job)]
    if (folder / "checkpoints" / "last.ckpt").is_file():
        cmd.append("--ckpt_path=last")
        print(f"resume: {folder}", flush=True)
    _call(cmd, plan.cwd, plan.root / "logs" / f"{job.id.replace('/', '-')}.log", folder)
    folder = folder_of(plan, job.id)
    if not finished(folder, job):
        raise SystemExit(f"{folder}: the run ended without its final artifacts")
    write_settings(folder, wanted)


def run_tokenize(plan: Plan, job: Job) -> None:
    from prise.training.tokenize_checkpoint import tokenize  # imports torch: only where needed

    out = stage1_checkpoint(plan, job.id)
    if out.is_file():
        print(f"skip (built): {out}")
        return
    assert job.stage1_of is not None
    out.parent.mkdir(parents=True, exist_ok=True)
    target, stats = tokenize(stage1_checkpoint(plan, job.stage1_of), int(job.args[0]), out=out)
    print(f"vocabulary |V| = {stats['vocab_size']}: {target}")


def run(plan: Plan, job_id: str) -> None:
    """Do one job, then write its marker (Snakemake's output)."""
    job = plan[job_id]
    if job.kind == "fit":
        run_fit(plan, job)
    elif job.kind == "demos":
        _call(
            [*plan.commands["data"], *job.args],
            plan.cwd,
            plan.root / "logs" / f"{job.id.replace('/', '-')}.log",
        )
    elif job.kind == "tokenize":
        run_tokenize(plan, job)
    else:
        from prise.study.tables import write_table

        write_table(plan, job)
    if plan.archive is not None and job.kind in ("fit", "table"):
        from prise.study.archive import save_results

        try:
            save_results(plan.root, plan.archive)
        except (OSError, ValueError) as err:  # the run is safe in its folder: say so, go on
            print(f"results not archived: {err}", file=sys.stderr, flush=True)
    write_text_atomic(marker(plan, job_id), time.strftime("%Y-%m-%d %H:%M:%S\n"))


def main(argv: list[str] | None = None) -> int:
    plan_file, job_id = argv if argv is not None else sys.argv[1:]
    run(Plan.from_json(Path(plan_file).read_text()), job_id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
