"""A study's results and stage Is, without its other checkpoints: a folder to commit and restore from.

A study's root holds gigabytes (checkpoints, videos, wandb runs) that no repository should carry,
and a few megabytes that are its result: each finished run's ``eval/results.json``, the settings
it ran with (``study_settings.json``) and, for a pretraining, stage II's
``skill_vocabulary_stats.json`` (zeta), its wall time by phase (``timing.json``), its resolved
config (``config.yaml``), its logged curves (``metrics.csv``) and its stage I as
`prise.study.stage1_archive` slims it (2.8 MB on the CPU study: every run of its seed starts from
it, and retraining it on a fresh machine costs over an hour and, at another thread count, gives
another model); plus its tables and each job's wall time (Snakemake's ``.study/benchmarks/``,
archived as ``benchmarks/``). `save_results` copies those into an archive with the root's layout;
`restore_results` copies them back into a root (a fresh clone's, another machine's). A restored
run counts as finished: the study skips it, `prise-report` and the ablation tables read it, a
restored stage I is not trained again, and one whose few-shot runs are all restored is not trained
again even where the archive lacks its checkpoint.

    prise-study cpu --seeds 0 1 2 3 --results results/cpu    # restore, then archive each run

A run's files are never overwritten with other contents, in either direction (an error names
both files). A rerun beside an archived run (``<name>-1``: a stage I retrained beside its restored
record) is archived only when its results differ, with a warning, so one result is not kept
twice; its stage I, when its training record is the archived run's to the byte and the archive
has none for that run, is archived as that run's. Tables and wall times are derived, so the newer
replaces the older. A run's ``timing.json``, ``config.yaml`` and stage I are records of one run
(its times, its paths), copied where there is none and otherwise left as they are (a rerun with
the same results takes other times). (The ``timings.json`` files of archives from before
Snakemake are records of their runs' times.)
"""

from __future__ import annotations

import re
from pathlib import Path

from prise.core.atomic_write import atomic_path
from prise.core.phase_clock import TIMING_FILE
from prise.core.user_warning import warn_user
from prise.experiments.settings import SETTINGS_FILE
from prise.study.layout import stage1_file
from prise.study.stage1_archive import archived_stage1

# per finished run (a folder holding SETTINGS_FILE, which the study writes when a run finishes)
RUN_FILES = ("eval/results.json", SETTINGS_FILE, "skill_vocabulary_stats.json")
# copied where absent, never replaced: a run's times, and its resolved config (machine paths in it)
# and its logged curves (``metrics.csv``: the choices' tables and the stage-I budget read them)
RUN_RECORDS = (TIMING_FILE, "config.yaml", "metrics.csv")
TABLES = ("report*.md", "ablations/*.md", "choices/*.md")
BENCHMARKS = ".study/benchmarks"  # Snakemake's, one per job
# a report's figures are derived, megabytes over a study's life, and not archived: their links go
FIGURE_LINK = re.compile(r"^!\[[^\]]*\]\([^)]+\.png\)\s*$")
RERUN = re.compile(r"^(.+)-(\d+)$")  # a run folder's name beside an earlier run of its name
NO_FIGURES = "(Its figures are not archived: `prise-report` remakes them from the runs archived here.)"


def _archived_table(table: Path) -> bytes:
    """A table's text as archived: without links to figures the archive does not hold."""
    lines = table.read_text().splitlines()
    kept = [line for line in lines if not FIGURE_LINK.match(line)]
    if len(kept) < len(lines):
        kept += ["", NO_FIGURES]
    return ("\n".join(kept) + "\n").encode()


def _finished_runs(root: Path) -> list[Path]:
    return sorted(p.parent for p in root.rglob(SETTINGS_FILE) if p.parent != root)


def _copy(src: Path, dst: Path, replace: bool = False, data: bytes | None = None) -> bool:
    """Copy ``src`` (or write ``data``, derived from it) to ``dst`` atomically; ``False`` when
    ``dst`` already holds the same bytes. A ``dst`` with other contents is an error unless ``replace``."""
    data = src.read_bytes() if data is None else data
    if dst.is_file():
        if dst.read_bytes() == data:
            return False
        if not replace:
            raise ValueError(
                f"{dst} differs from {src}: two results of one run; keep one (move the other away) "
                "or restore into another root"
            )
    with atomic_path(dst) as tmp:
        tmp.write_bytes(data)
    return True


def _rerun_of(run: Path, src_root: Path, dst_root: Path) -> Path | None:
    """The archived run that ``run`` reran with the same results, if it is one: a run folder
    ``<name>-<n>`` (`run_naming.run_folder`'s name beside a finished ``<name>``, as a stage I
    retrained beside its restored record gets) whose results files equal those of the archive's
    ``<name>``. Not archived again: it would be a second copy of one result."""
    match = RERUN.match(run.name)
    if match is None:
        return None
    base = dst_root / run.parent.relative_to(src_root) / match.group(1)
    if not (base / SETTINGS_FILE).is_file():
        return None
    same = all(
        (run / n).is_file() == (base / n).is_file()
        and (not (run / n).is_file() or (run / n).read_bytes() == (base / n).read_bytes())
        for n in RUN_FILES
    )
    if not same:
        warn_user(
            f"{run}: reran {base.name} with other results (a stage I retrained with another thread "
            f"count is another model); archived beside it as {run.name}"
        )
        return None
    return base


def _same_training(run: Path, base: Path) -> bool:
    """Whether ``run`` logged ``base``'s training record byte for byte (both have one)."""
    ours, theirs = run / "metrics.csv", base / "metrics.csv"
    return ours.is_file() and theirs.is_file() and ours.read_bytes() == theirs.read_bytes()


def _copy_stage1(run: Path, target: Path, into_study: bool) -> bool:
    """Copy ``run``'s finished stage I to ``target`` (slimmed on its way into an archive) where
    ``target`` has none; one there is left as it is (a run's own file, or the same model's)."""
    src, dst = stage1_file(run), stage1_file(target)
    if not src.is_file() or dst.exists():
        return False
    if into_study:
        return _copy(src, dst)
    try:
        data = archived_stage1(src)
    except ValueError as err:  # unreadable (CheckpointFileError): the run's other files still go
        warn_user(f"{err}; the stage I of {run} is not archived")
        return False
    return _copy(src, dst, data=data)


def _sync(src_root: Path, dst_root: Path, into_study: bool) -> list[Path]:
    copied = []
    for run in _finished_runs(src_root):
        if not into_study and (base := _rerun_of(run, src_root, dst_root)) is not None:
            if _same_training(run, base) and _copy_stage1(run, base, into_study=False):
                copied.append(stage1_file(base))
            continue
        target = dst_root / run.relative_to(src_root)
        if into_study and target.is_dir() and not (target / SETTINGS_FILE).is_file():
            raise ValueError(
                f"{target}: an unfinished run of the same name is there; move it away to restore {run}"
            )
        for name in RUN_FILES:
            if (run / name).is_file() and _copy(run / name, target / name):
                copied.append(target / name)
        for name in RUN_RECORDS:
            if (run / name).is_file() and not (target / name).exists() and _copy(run / name, target / name):
                copied.append(target / name)
        if _copy_stage1(run, target, into_study):
            copied.append(stage1_file(target))
    if not into_study:  # a study remakes its tables from its runs, and times its own jobs
        for pattern in TABLES:
            for table in sorted(src_root.glob(pattern)):
                target = dst_root / table.relative_to(src_root)
                if _copy(table, target, replace=True, data=_archived_table(table)):
                    copied.append(target)
        for bench in sorted((src_root / BENCHMARKS).rglob("*.tsv")):
            target = dst_root / "benchmarks" / bench.relative_to(src_root / BENCHMARKS)
            if _copy(bench, target, replace=True):
                copied.append(target)
    return copied


def save_results(root: str | Path, archive: str | Path) -> list[Path]:
    """Copy the finished runs' results, their stage Is, the tables and the wall times of the study
    under ``root`` into ``archive``; returns the files written (none when it is up to date)."""
    return _sync(Path(root), Path(archive), into_study=False)


def restore_results(archive: str | Path, root: str | Path) -> list[Path]:
    """Copy an archive's runs and stage Is into the study ``root`` (tables are remade by the study); returns
    the files written. Refuses a run that is there unfinished or different."""
    archive = Path(archive)
    if not archive.is_dir():
        return []
    return _sync(archive, Path(root), into_study=True)
