"""A study's table jobs: the report of its root's runs, an ablation's table, a choice's table, each
written to the study root from the runs' files (`prise.report`, `prise.experiments`)."""

from __future__ import annotations

import json
from pathlib import Path

from prise.core.atomic_write import write_text_atomic
from prise.experiments.ablations import ABLATIONS
from prise.experiments.choices import CHOICES, choice_table
from prise.experiments.plan import Job, Plan
from prise.experiments.settings import SETTINGS_FILE
from prise.experiments.stage1_budget import stage1_curve_table, validation_curve
from prise.report.ablation_table import ablation_table
from prise.report.tables import report
from prise.study.layout import folder_of
from prise.training.tracking.run_naming import RunName


def _zeta(folder: Path) -> list[float]:
    """The code-collapse zeta stage II logged in a stage-I run's folder (none if absent)."""
    try:
        zeta = json.loads((folder / "skill_vocabulary_stats.json").read_text()).get("zeta")
    except (OSError, json.JSONDecodeError):
        return []
    return [float(zeta)] if zeta is not None else []


def _record_of(plan: Plan, job_id: str) -> Path:
    """A pretraining's first record: its own folder where that logged a validation curve (the run,
    or its record restored from the archive), else the newest. A stage I retrained beside its
    record (``-1``) reproduces it or is archived beside it with a warning; either way the table
    keeps the record's curve and wall time, not the retrain's."""
    first = plan.root / job_id
    return first if validation_curve(first) else folder_of(plan, job_id)


def _finished_pretrainings(plan: Plan, rows: dict[str, str]) -> dict[int, Path]:
    """Each seed's pretraining record (`_record_of`): the table's own seeds, and every other seed
    of the same pretraining already finished under the root (run before, or restored from the
    archive), so a study over fewer seeds does not shrink an archived table to its own."""
    folders = {int(s): _record_of(plan, r) for s, r in rows.items()}
    for job_id in rows.values():
        group = Path(job_id).name.rsplit("-s", 1)[0]
        for settings in (plan.root / job_id).parent.glob(f"{group}-s*/{SETTINGS_FILE}"):
            seed = RunName.seed_in(settings.parent.name, group)
            if seed is not None and seed not in folders:
                folders[seed] = _record_of(plan, str(Path(job_id).parent / f"{group}-s{seed}"))
    return folders


def write_table(plan: Plan, job: Job) -> str:
    """Write the table of a ``table`` job and print it; returns its text."""
    table = job.table or {}
    if table["type"] == "report":
        out = plan.root / table["out"]
        # every finished run in its runs' folders, not only this invocation's: a study over some
        # methods or seeds would otherwise archive a report.md of that part as the root's report
        folders = sorted({folder_of(plan, r).parent for r in table["runs"]})
        text = report(folders, out, table.get("paper"))
    elif table["type"] == "ablation":
        ablation = ABLATIONS[table["name"]]
        rows = {v: [folder_of(plan, r) for r in ids] for v, ids in table["rows"].items()}
        zetas = {
            v: [z for s in stages for z in _zeta(folder_of(plan, s))]
            for v, stages in table["zeta_of"].items()
        }
        text = ablation_table(
            table["name"],
            ablation.about,
            rows,
            table["method"],
            zetas if table["method"] == "prise" else None,
            default=ablation.default,
        )
        out = plan.root / "ablations" / f"{table['name']}.md"
        write_text_atomic(out, text + "\n")
    elif table["type"] == "stage1_curve":
        text, _ = stage1_curve_table(_finished_pretrainings(plan, table["rows"]))
        out = plan.root / "choices" / "stage1_epochs.md"
        write_text_atomic(out, text + "\n")
    else:
        rows = {v: [folder_of(plan, r) for r in ids] for v, ids in table["rows"].items()}
        text, _ = choice_table(CHOICES[table["name"]], rows)
        out = plan.root / "choices" / f"{table['name']}.md"
        write_text_atomic(out, text + "\n")
    print(f"\n{text}\n\nwritten: {out}", flush=True)
    return text
