"""`prise-study libero`: the paper's two LIBERO protocols end to end, resumable, then their reports.

Given LIBERO's downloaded ``libero_90/`` and ``libero_10/`` folders (README: "LIBERO: use the real
files"):

1. per seed, stage I + II on LIBERO-90 (``configs/libero/libero90_pretrain.yaml``);
2. per seed, LIBERO-90 multitask: PRISE, ACT and BC ResNet-T from scratch, each evaluated at its
   last checkpoint with 20 rollouts per task (Zheng et al., 2024, Table 2: 54.2 / 47.7 / 16.7);
3. per seed, LIBERO-LONG 5-shot on the paper's 8 tasks, one policy per task: PRISE, PRISE w/o
   BPE, BC scratch and pretrained, ACT scratch and pretrained, 40 episodes per evaluation, 10
   evaluations (Table 3: 52.7 / 43.5 / 40.4 / 39.0 / 41.5 / 42.0);
4. ``prise-report`` of each protocol with the paper's figures: ``<root>/report_libero90.md`` and
   ``<root>/report_libero10.md``.

    prise-study libero --data data/libero --seeds 0 1 2 3 --devices 8
    prise-study libero --data data/libero --dry-run      # check the data, print every command
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from prise.core.suites import DEMO_SUFFIX
from prise.experiments.libero import DOWNLOAD_HINT, LIBERO, LiberoScale
from prise.experiments.scales import Method
from prise.report.tables import report
from prise.study.study import Study
from prise.training.tracking.run_naming import RunName, task_set_label


class LiberoStudy(Study):
    """The LIBERO study (see the module docstring); runs and resumes exactly as the MetaWorld one.

    Args:
        scale: a `LiberoScale` (``LIBERO`` with another ``data_dir``/``root`` for your folders).
        seeds: seeds: each pretrains once and trains every run.
        tasks: LIBERO-LONG tasks of the few-shot protocol (default: the paper's 8).
        methods: method names to run, in either protocol (default: all).
        devices: devices per run (DDP when more than one).
        dry_run: check the data and print the commands instead of running them.
    """

    def __init__(
        self,
        scale: LiberoScale = LIBERO,
        seeds: Sequence[int] = (0,),
        tasks: Sequence[str] | None = None,
        methods: Sequence[str] | None = None,
        devices: int = 1,
        dry_run: bool = False,
    ) -> None:
        known = [m.name for m in (*scale.methods, *scale.multitask_methods)]
        unknown = [m for m in methods or [] if m not in known]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; the LIBERO study has {sorted(set(known))}")
        pick = (lambda ms: [m for m in ms if m.name in methods]) if methods else list  # noqa: E731
        super().__init__(replace(scale, methods=pick(scale.methods)), seeds, tasks, None, devices)
        self.libero = scale
        self.multitask_methods = pick(scale.multitask_methods)
        self.dry_run = dry_run

    def generate(self) -> None:
        """LIBERO's demos are downloaded, not generated: check they are there."""
        data = Path(self.scale.data_dir)
        for suite, tasks in (("libero_90", None), ("libero_10", self.tasks)):
            folder = data / suite
            files = sorted(folder.glob(f"*{DEMO_SUFFIX}")) if folder.is_dir() else []
            if not files:
                raise ValueError(f"{folder}: no LIBERO demo files (*{DEMO_SUFFIX}); {DOWNLOAD_HINT}")
            missing = [t for t in tasks or [] if not (folder / f"{t}{DEMO_SUFFIX}").is_file()]
            if missing:
                raise ValueError(f"{folder}: no demo file for {missing}; {DOWNLOAD_HINT}")
        print(f"LIBERO data: {data} (libero_90/, libero_10/)")

    def fit(self, experiment: str, config: str, run: RunName, overrides: list[str], root: Path | None = None,
            finished=None) -> Path:  # type: ignore[no-untyped-def]  # fmt: skip
        overrides = [*overrides, *self.libero.extra.get(experiment, ())]
        if not self.dry_run:
            return super().fit(experiment, config, run, overrides, root, finished)
        base = (root or self.root) / experiment
        print(f"would run: prise fit --config {config} --trainer.default_root_dir={base} "
              f"--data.init_args.data_dir={self.scale.data_dir} {' '.join(overrides)}")  # fmt: skip
        return base / run.name

    def multitask_run(self, method: Method, seed: int, stage1: Path) -> Path:
        """One LIBERO-90 multitask run of ``method`` with training seed ``seed``."""
        tasks = list(self.libero.multitask_tasks)
        args = [
            f"--seed_everything={seed}",
            "--data.init_args.tasks=[" + ",".join(tasks) + "]",
            *method.overrides,
        ]
        if method.pretrained:
            args.append(f"--model.init_args.pretrained={stage1}")
        run = RunName(method.name, "libero", task_set_label(tasks), seed)
        return self.fit("multitask", method.config, run, args)

    def run(self) -> str:
        """Every step of both protocols; returns the two reports."""
        self.generate()
        multitask: list[Path] = []
        fewshot: list[Path] = []
        for seed in self.seeds:
            stage1 = self.pretrain(seed)
            multitask += [self.multitask_run(m, seed, stage1) for m in self.multitask_methods]
            fewshot += [self.fewshot_run(m, t, seed, stage1) for t in self.tasks for m in self.scale.methods]
        if self.dry_run:
            runs = len(self.seeds) * (1 + len(self.multitask_methods)) + len(fewshot)
            return f"dry run: {runs} runs planned; nothing was started"
        texts = []
        for name, folders in (("libero90", multitask), ("libero10", fewshot)):
            if folders:
                text = report(folders, self.root / f"report_{name}.md", name)
                texts.append(f"## {name}\n\n{text}")
                print(f"\n{texts[-1]}\n\nreport: {self.root / f'report_{name}.md'}")
        return "\n\n".join(texts)
