"""A study's plan as data: every step it takes, as `Job` s that name what they need.

A plan is built by `prise.experiments.plan_builder.PlanBuilder` from a scale, its seeds, tasks and
methods, and optionally one of the paper's ablations or a tuned choice. It knows nothing of how
jobs run: `prise.study` hands it to Snakemake (one rule, one job per entry), which skips finished
jobs, runs several at once, and reruns a job whose settings changed.

Job ids are paths below the study root: ``demos/pretrain``, ``pretrain/pretrain-metaworld-mt45-s0``,
``fewshot/prise-metaworld-hand-insert-s0``, ``ablations/num_codes-20/fewshot/...``,
``tables/report``. A run's folder is the run folder of its id (`prise.training.tracking.run_naming`).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

JobKind = Literal["demos", "fit", "tokenize", "table"]
STAGE1 = "{stage1}"  # in a job's arguments: the checkpoint of its `stage1_of` job, found when it runs


@dataclass(frozen=True)
class Job:
    """One step of a study.

    Attributes:
        id: its path below the study root (unique in a plan).
        kind: ``demos`` (prise-data), ``fit`` (prise fit), ``tokenize`` (stage II of another
            |V| on a stage-I checkpoint) or ``table`` (a report or an ablation's table).
        args: ``fit``: the arguments after ``prise fit``; ``demos``: after ``prise-data``;
            ``tokenize``: the vocabulary size.
        needs: ids of the jobs whose outputs it reads.
        group: what it counts as in the summary of wall time: ``demos``, ``pretrain``, a method.
        pretraining: a stage-I run (finished when its stage-I checkpoint is there).
        stage1_of: the job whose stage-I checkpoint ``{stage1}`` in ``args`` stands for.
        metric: a run without rollouts (a choice's) is finished when it logged this metric at
            this step (``(name, steps)``); others when their stage-I checkpoint or final
            ``results.json`` is there.
        table: for a table: its kind (``report``, ``ablation``, ``choice``) and what it reads.
    """

    id: str
    kind: JobKind
    args: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    group: str = ""
    pretraining: bool = False
    stage1_of: str | None = None
    metric: tuple[str, int] | None = None
    table: dict[str, Any] | None = None


@dataclass
class Plan:
    """The jobs of one study under ``root``, in order, and where and how they run.

    Attributes:
        root: the study's root folder (absolute).
        cwd: where commands run (the repository: configs are relative to it).
        jobs: every job, in order.
        archive: a folder each finished run's results are copied to (``--results``).
        extra: arguments appended to every ``prise fit`` of an experiment (``pretrain``,
            ``fewshot``, ``multitask``): devices, a test's tiny sizes.
        done: ids of the jobs found finished (with today's settings) when the plan was written.
        commands: the command lines a job calls, by what they do: ``fit`` (``prise fit``) and
            ``data`` (``prise-data``); a cluster's wrapper (``srun ...``) goes in front of them.
    """

    root: Path
    cwd: Path
    jobs: list[Job] = field(default_factory=list)
    archive: Path | None = None
    extra: dict[str, list[str]] = field(default_factory=dict)
    done: list[str] = field(default_factory=list)
    commands: dict[str, list[str]] = field(
        default_factory=lambda: {
            "fit": [sys.executable, "-m", "prise.cli", "fit"],
            "data": [sys.executable, "-m", "prise.cli.data"],
        }
    )

    def __post_init__(self) -> None:
        ids = [j.id for j in self.jobs]
        if len(ids) != len(set(ids)):
            raise ValueError(
                f"a plan holds two jobs of one id: {sorted({i for i in ids if ids.count(i) > 1})}"
            )

    def __getitem__(self, job_id: str) -> Job:
        return next(j for j in self.jobs if j.id == job_id)

    def to_json(self) -> str:
        data = {
            "root": str(self.root),
            "cwd": str(self.cwd),
            "jobs": [asdict(j) for j in self.jobs],
            "archive": str(self.archive) if self.archive else None,
            "extra": self.extra,
            "done": self.done,
            "commands": self.commands,
        }
        return json.dumps(data, indent=1)

    @staticmethod
    def from_json(text: str) -> Plan:
        data = json.loads(text)
        tuples = ("args", "needs", "metric")
        jobs = [
            Job(**{k: tuple(v) if k in tuples and v is not None else v for k, v in j.items()})
            for j in data["jobs"]
        ]
        archive = Path(data["archive"]) if data.get("archive") else None
        return Plan(
            Path(data["root"]),
            Path(data["cwd"]),
            jobs,
            archive,
            data["extra"],
            data["done"],
            data["commands"],
        )
