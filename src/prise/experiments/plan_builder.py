"""Builds a study's `Plan` from a scale: demos, a stage I per seed, runs, tables, ablations, choices.

The scales are `prise.experiments.scales` (MetaWorld) and `prise.experiments.libero`; a method's
config and overrides come from `prise.experiments.methods`, an ablation's values from
`prise.experiments.ablations` and a choice's from `prise.experiments.choices`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from prise.experiments.ablations import ABLATIONS, Ablation, check_values
from prise.experiments.choices import CHOICES
from prise.experiments.libero import LiberoScale
from prise.experiments.methods import Method
from prise.experiments.plan import STAGE1, Job
from prise.experiments.scales import Scale
from prise.experiments.settings import run_settings
from prise.training.tracking.run_naming import RunName, task_set_label


def _fit(
    job_id: str,
    config: str,
    data_dir: str,
    overrides: Sequence[str],
    group: str,
    needs: Sequence[str],
    stage1_of: str | None = None,
    pretraining: bool = False,
) -> Job:
    args = ("--config", config, f"--data.init_args.data_dir={data_dir}", *overrides)
    if stage1_of is not None:
        args += (f"--model.init_args.pretrained={STAGE1}",)
    return Job(
        job_id, "fit", args, (*needs, *([stage1_of] if stage1_of else [])), group, pretraining, stage1_of
    )


def _stage_one(jobs: dict[str, Job], job_id: str) -> str | None:
    """The pretraining job behind a run (through a `tokenize` of its checkpoint), if any."""
    job = jobs[job_id]
    while job.stage1_of is not None:
        job = jobs[job.stage1_of]
    return job.id if job.pretraining else None


def _table_of_rows(job_id: str, rows: dict[str, list[str]], table: dict) -> Job:
    """An ablation's or a choice's table job: it needs every run of every row (value)."""
    return Job(
        job_id, "table", needs=tuple(r for ids in rows.values() for r in ids), group="tables", table=table
    )


def _prefix(base: str, job_id: str) -> str:
    return f"{base}/{job_id}" if base else job_id


class PlanBuilder:
    """Builds the jobs of a scale's study (and its ablations and choices) for some seeds.

    Args:
        scale: the scale (`SCALES`, or `LIBERO` for both LIBERO protocols).
        seeds: each pretrains once and trains every run.
        tasks: held-out tasks of the few-shot runs (default: the scale's).
        methods: method names to run (default: all of the scale's).
        cwd: where the scale's configs are (the repository).
    """

    def __init__(
        self,
        scale: Scale,
        seeds: Sequence[int],
        tasks: Sequence[str] | None = None,
        methods: Sequence[str] | None = None,
        cwd: Path = Path("."),
    ) -> None:
        self.scale, self.seeds, self.cwd = scale, list(seeds), cwd
        self.tasks = list(tasks or scale.fewshot_tasks)
        every = [*scale.methods, *(scale.multitask_methods if isinstance(scale, LiberoScale) else [])]
        unknown = [m for m in methods or [] if m not in {x.name for x in every}]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; this study has {sorted({m.name for m in every})}")
        keep = (lambda ms: [m for m in ms if m.name in methods]) if methods else list  # noqa: E731
        self.methods: list[Method] = keep(scale.methods)
        self.multitask: list[Method] = keep(scale.multitask_methods) if isinstance(scale, LiberoScale) else []

    # --- the pieces --------------------------------------------------------------------------------
    def demos(self) -> list[Job]:
        """MetaWorld's demos, generated (LIBERO's are downloaded: no job)."""
        s = self.scale
        if isinstance(s, LiberoScale):
            return []
        return [
            Job(
                f"demos/{part}",
                "demos",
                (
                    "metaworld",
                    "--tasks",
                    *tasks,
                    "--demos",
                    str(n),
                    "--obs",
                    s.obs,
                    "--out",
                    s.data_dir,
                    *s.generate_args,
                ),
                group="demos",
            )
            for part, tasks, n in (
                ("pretrain", s.pretrain_tasks, s.pretrain_demos),
                ("fewshot", s.fewshot_tasks, s.fewshot_pool),
            )
        ]

    def _fewshot_demos(self, seed: int) -> list[str]:
        """Each seed's own demos of a larger pool (the scale's ``fewshot_pool``), when it has one."""
        s = self.scale
        if s.fewshot_pool <= s.fewshot_demos:
            return []
        return [
            f"--data.init_args.max_demos_per_task={s.fewshot_demos}",
            f"--data.init_args.demo_seed={seed}",
        ]

    def _demos(self, part: str) -> tuple[str, ...]:
        return () if isinstance(self.scale, LiberoScale) else (f"demos/{part}",)

    def pretrain_id(self, seed: int, base: str = "") -> str:
        s = self.scale
        return _prefix(
            base,
            f"pretrain/{RunName('pretrain', s.benchmark, task_set_label(list(s.pretrain_tasks)), seed).name}",
        )

    def pretrain(self, seed: int, base: str = "", overrides: Sequence[str] = ()) -> Job:
        """Stage I + II of ``seed`` (every seed pretrains: its randomness is part of the result)."""
        s = self.scale
        args = [
            f"--seed_everything={seed}",
            "--data.init_args.tasks=[" + ",".join(s.pretrain_tasks) + "]",
            *s.fit_overrides,
            *overrides,
        ]
        return _fit(
            self.pretrain_id(seed, base),
            s.pretrain_config,
            s.data_dir,
            args,
            "pretrain",
            self._demos("pretrain"),
            pretraining=True,
        )

    def fewshot(
        self,
        method: Method,
        task: str,
        seed: int,
        base: str = "",
        overrides: Sequence[str] = (),
        stage1_of: str | None = None,
        experiment: str = "fewshot",
    ) -> Job:
        """One few-shot run of ``method`` on ``task`` with training seed ``seed``."""
        run = RunName(method.name, self.scale.benchmark, task_set_label([task]), seed)
        args = [
            f"--seed_everything={seed}",
            f"--data.init_args.tasks=[{task}]",
            *self._fewshot_demos(seed),
            *self.scale.fit_overrides,
            *method.overrides,
            *overrides,
        ]
        stage1 = (stage1_of or self.pretrain_id(seed)) if method.pretrained else None
        return _fit(
            _prefix(base, f"{experiment}/{run.name}"),
            method.config,
            self.scale.data_dir,
            args,
            method.name,
            self._demos("fewshot"),
            stage1,
        )

    def multitask_run(self, method: Method, seed: int) -> Job:
        """One LIBERO-90 multitask run of ``method`` with training seed ``seed``."""
        assert isinstance(self.scale, LiberoScale)
        tasks = list(self.scale.multitask_tasks)
        run = RunName(method.name, "libero", task_set_label(tasks), seed)
        args = [
            f"--seed_everything={seed}",
            "--data.init_args.tasks=[" + ",".join(tasks) + "]",
            *method.overrides,
        ]
        return _fit(
            f"multitask/{run.name}",
            method.config,
            self.scale.data_dir,
            args,
            method.name,
            (),
            self.pretrain_id(seed) if method.pretrained else None,
        )

    def stage1_table(self) -> Job:
        """The pretrainings' validation curves and the stage-I budget they choose
        (`prise.experiments.stage1_budget`)."""
        rows = {str(seed): self.pretrain_id(seed) for seed in self.seeds}
        table = {"type": "stage1_curve", "rows": rows}
        return Job("tables/stage1-epochs", "table", needs=tuple(rows.values()), group="tables", table=table)

    @staticmethod
    def report(job_id: str, runs: Sequence[Job], out: str, paper: str | None) -> Job:
        table = {"type": "report", "runs": [r.id for r in runs], "out": out, "paper": paper}
        return Job(job_id, "table", needs=tuple(r.id for r in runs), group="tables", table=table)

    # --- whole studies -----------------------------------------------------------------------------
    def study(self) -> list[Job]:
        """The method table: demos, stage I per seed, every method on every task and seed, the report.

        On MetaWorld a study whose methods all train from scratch (BC and ACT) plans no stage I
        and no pretraining demos: on 2 cores each stage I is half an hour, and MT45's demos
        longer, that nothing of it would read."""
        libero = isinstance(self.scale, LiberoScale)
        stage1 = libero or any(m.pretrained for m in self.methods)
        jobs = [j for j in self.demos() if stage1 or j.id != "demos/pretrain"]
        runs: list[Job] = []
        for seed in self.seeds:
            if stage1:
                jobs.append(self.pretrain(seed))
            runs += [self.fewshot(m, t, seed) for t in self.tasks for m in self.methods]
        jobs += runs
        if not libero:
            tables = [self.stage1_table()] if stage1 else []
            return [*jobs, *tables, self.report("tables/report", runs, "report.md", self.scale.paper)]
        multitask = [self.multitask_run(m, seed) for seed in self.seeds for m in self.multitask]
        return [
            *jobs,
            *multitask,
            self.report("tables/report_libero90", multitask, "report_libero90.md", "libero90"),
            self.report("tables/report_libero10", runs, "report_libero10.md", "libero10"),
        ]

    def main_value(self, name: str) -> str:
        """The value of an ablated setting that the main study runs (its runs are that row): what
        the method's config sets where the ablation names the key (one source: the config),
        else the ablation's default."""
        ablation = ABLATIONS[name]
        if ablation.config_key:
            method = next(m for m in self.scale.methods if m.name == ablation.method)
            configured = run_settings(self.cwd / method.config, []).get(ablation.config_key)
            if configured is not None:
                return str(configured)
        return ablation.default

    def ablation(self, name: str, values: Sequence[str] | None = None) -> list[Job]:
        """The ablation's method on the held-out tasks for each value and seed, then its table.

        The default value's runs are the main study's; a value that changes stage I gets its own
        stage I per seed (under ``ablations/<name>-<value>/``); a vocabulary size gets a `tokenize`
        of the seed's main stage I."""
        ablation: Ablation = ABLATIONS[name]
        values = check_values(ablation, values or ablation.values)
        method = next((m for m in self.scale.methods if m.name == ablation.method), None)
        if method is None:
            raise ValueError(
                f"this scale has no {ablation.method} method to ablate; it has "
                f"{[m.name for m in self.scale.methods]}"
            )
        default = self.main_value(name)
        jobs, rows = self.demos(), {}
        for value in values:
            base = "" if value == default else f"ablations/{name}-{value}"
            runs_as = (
                method if ablation.run_method is None else replace(method, name=ablation.run_method(value))
            )
            own_stage = bool(base) and bool(ablation.pretrain(value))
            rows[value] = []
            for seed in self.seeds:
                stage1 = self.pretrain_id(seed, base if own_stage else "")
                stage = self.pretrain(
                    seed, base if own_stage else "", ablation.pretrain(value) if own_stage else ()
                )
                jobs.append(stage)
                if ablation.vocab_size and base:
                    vocab = Job(
                        f"{base}/stage1-s{seed}-vocab{value}",
                        "tokenize",
                        (value,),
                        (stage1,),
                        "tokenize",
                        stage1_of=stage1,
                    )
                    jobs.append(vocab)
                    stage1 = vocab.id
                # the default value's row is the main study's runs as they ran: the value's override
                # there is the config's own setting, or a class default the config leaves unset,
                # which a run's record lacks (so naming it would rerun the main study's runs)
                overrides = ablation.fewshot(value) if base else ()
                for task in self.tasks:
                    run = self.fewshot(runs_as, task, seed, base, overrides, stage1)
                    jobs.append(run)
                    rows[value].append(run.id)
        by_id = {j.id: j for j in jobs}  # stage Is shared by values, once
        jobs = list(by_id.values())
        table = {
            "type": "ablation",
            "name": name,
            "rows": rows,
            "method": ablation.method,
            "zeta_of": {v: sorted({_stage_one(by_id, r) for r in ids} - {None}) for v, ids in rows.items()},
        }
        return [*jobs, _table_of_rows(f"tables/ablation-{name}", rows, table)]

    def choice(self, name: str, values: Sequence[str] | None = None) -> list[Job]:
        """A tuned setting picked on pretraining tasks' validation data, never on held-out tasks."""
        choice = CHOICES[name]
        ablation = choice.ablation
        leaked = sorted(set(choice.tasks) & (set(self.scale.fewshot_tasks) | set(self.tasks)))
        if leaked:
            raise ValueError(f"the {name} choice would train on held-out tasks {leaked}")
        trained = [m for n in choice.method_names for m in self.scale.methods if m.name == n]
        if len(trained) != len(choice.method_names):
            raise ValueError(
                f"the {name} choice trains {list(choice.method_names)}; this scale has "
                f"{[m.name for m in self.scale.methods]}"
            )
        jobs, rows = self.demos(), {}
        for value in check_values(ablation, values or ablation.values):
            base = f"choices/{name}-{value}"
            rows[value] = []
            for seed, method, task in itertools.product(self.seeds, trained, choice.tasks):
                if method.pretrained:
                    jobs.append(self.pretrain(seed))
                run = self.fewshot(method, task, seed, base, [*ablation.fewshot(value), *choice.overrides()])
                needs = (
                    *(n for n in run.needs if n != "demos/fewshot"),
                    "demos/pretrain",
                )  # pretraining tasks
                jobs.append(replace(run, needs=needs, metric=(choice.metric, choice.steps)))
                rows[value].append(run.id)
        jobs = list({j.id: j for j in jobs}.values())
        table = {"type": "choice", "name": name, "rows": rows}
        pretrained = any(m.pretrained for m in trained)
        return [
            *jobs,
            *([self.stage1_table()] if pretrained else []),
            _table_of_rows(f"tables/choice-{name}", rows, table),
        ]
