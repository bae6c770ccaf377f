"""`prise-study`: the MetaWorld 5-shot study end to end, resumable, then its report.

Steps (each skipped when its output is complete, resumed from ``last.ckpt`` when it was stopped):

1. demos: ``prise-data metaworld`` for the pretraining tasks and the held-out tasks;
2. per seed, stage I + II: ``prise fit`` of the pretraining config (every seed pretrains, so the
   seeds cover everything random);
3. per seed, method and held-out task: ``prise fit`` of the method's config with rollouts, from
   that seed's stage-I checkpoint;
4. ``prise-report`` over the few-shot runs: ``<root>/report.md`` and ``report.png``.

Scales: ``quickstart`` (a few minutes on 2 CPU cores: 10 pretraining tasks, PRISE vs BC on two
held-out tasks), ``cpu`` (the paper's protocol with state observations, sized for 2 cores) and
``paper`` (pixels and the paper's sizes; meant for GPUs).

    prise-study quickstart
    prise-study cpu --seeds 0 1 2 3
    prise-study paper --seeds 0 1 2 3 --devices 4
    prise-study cpu --ablation vocab_size --seeds 0 1     # one of the paper's ablations
    prise-study cpu --choose act_chunk                    # ACT's k, on pretraining tasks only
    prise-study libero --data data/libero --dry-run       # LIBERO's two protocols (study_libero.py)
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from functools import partial
from pathlib import Path

from prise.core.atomic_write import write_text_atomic
from prise.data.task_files import resolve_task_files
from prise.eval.results import RESULTS_FILE, ResultsError, ResultsFile
from prise.experiments.ablations import check_values
from prise.experiments.choices import CHOICES, choice_finished, choice_table
from prise.experiments.scales import NO_BPE, QUICKSTART_PRETRAIN_TASKS, SCALES, Method, Scale  # noqa: F401 (re-exported)
from prise.report.tables import report
from prise.study.archive import save_results
from prise.study.lock import RunBusy, RunLock, left_to_others, share_work, study_processes
from prise.study.progress import PlannedRun, StudyProgress
from prise.study.settings import run_settings, settings_changes, write_settings
from prise.training.tracking.run_naming import STAGE1_CKPT, RunName, run_folder, task_set_label


def _run(cmd: list[str], log: Path | None = None, on_start: Callable[[int], None] | None = None) -> float:
    """Run ``cmd`` (its output to ``log``), telling ``on_start`` its pid; returns its seconds."""
    print("$ " + " ".join(cmd), flush=True)
    start = time.perf_counter()
    if log is not None:  # keep the study's own output short: each run's output goes to its log file
        log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("w") if log is not None else contextlib.nullcontext() as f:
        out = {"stdout": f, "stderr": subprocess.STDOUT} if log is not None else {}
        proc = subprocess.Popen(cmd, **out)  # type: ignore[call-overload]
        if on_start is not None:
            on_start(proc.pid)
        returncode = proc.wait()
    if returncode != 0:
        where = f"; its output is in {log}" if log else ""
        raise RuntimeError(f"command failed with exit code {returncode}{where}: {' '.join(cmd)}")
    seconds = time.perf_counter() - start
    print(f"  done in {seconds:.0f} s", flush=True)
    return seconds


def _finished(folder: Path, pretraining: bool) -> bool:
    if pretraining:
        return (folder / "checkpoints" / STAGE1_CKPT).is_file()
    try:
        return ResultsFile.read(folder / "eval" / RESULTS_FILE).finished
    except ResultsError:
        return False


def _trains_nothing(plan: Iterable[PlannedRun]) -> bool:
    """Whether every run of ``plan`` but the demos is finished: then the study needs no demos."""
    return all(r.done for r in plan if r.key != "demos")


class Study:
    """The study at one scale, under its root folder.

    Args:
        scale: a `Scale` (see `SCALES`).
        seeds: seeds of the study: each pretrains once and trains every few-shot run.
        tasks: held-out tasks (default: the scale's).
        methods: method names to run (default: all of the scale's).
        devices: devices per run (with more than one, runs use DDP).
    """

    def __init__(
        self,
        scale: Scale,
        seeds: Sequence[int] = (0,),
        tasks: Sequence[str] | None = None,
        methods: Sequence[str] | None = None,
        devices: int = 1,
    ) -> None:
        self.scale, self.seeds, self.devices = scale, list(seeds), devices
        self.tasks = list(tasks or scale.fewshot_tasks)
        known = {m.name: m for m in scale.methods}
        unknown = [m for m in methods or [] if m not in known]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; this scale has {list(known)}")
        self.methods = [known[m] for m in methods] if methods else list(scale.methods)
        self.root = Path(scale.root)
        self.progress: StudyProgress | None = None  # set by `run`: the expected time, progress lines
        self.poll_s = 30.0  # how often a study process with nothing to take checks the others' runs
        self.results: Path | None = None  # an archive each finished run is copied to (`save`)

    def save(self) -> None:
        """Copy the finished runs' results into ``results`` (`prise.study.archive`), if set; a
        conflict is printed, not raised: the run itself is safe in its folder."""
        if self.results is None:
            return
        try:
            if written := save_results(self.root, self.results):
                print(f"results: {len(written)} files archived in {self.results}", flush=True)
        except (OSError, ValueError) as err:
            print(f"results not archived: {err}", file=sys.stderr, flush=True)

    def _report_progress(
        self, name: str, seconds: float, resumed: bool = False, elsewhere: bool = False
    ) -> None:
        if self.progress is not None and (line := self.progress.finished(name, seconds, resumed, elsewhere)):
            print(line, flush=True)

    def generate(self) -> None:
        s = self.scale
        seconds = 0.0
        for tasks, demos in ((s.pretrain_tasks, s.pretrain_demos), (s.fewshot_tasks, s.fewshot_demos)):
            seconds += _run([sys.executable, "-m", "prise.cli.data", "metaworld", "--tasks", *tasks,
                             "--demos", str(demos), "--obs", s.obs, "--out", s.data_dir, *s.generate_args])  # fmt: skip
        self._report_progress("demos", seconds)

    def _demos_done(self) -> bool:
        try:
            files = resolve_task_files(
                [*self.scale.pretrain_tasks, *self.scale.fewshot_tasks], self.scale.data_dir
            )
        except (FileNotFoundError, ValueError):
            return False
        return all(f.is_file() for f in files)

    def planned(self, experiment: str, run: RunName, root: Path | None = None, kind: str = "") -> PlannedRun:
        """A run of the plan, named as `fit` reports it (``kind``: a prefix of its timing key)."""
        base = (root or self.root) / experiment
        folder = run_folder(base, run.name, resume=True)
        key = kind + ("pretrain" if experiment == "pretrain" else run.method)
        done = folder.exists() and _finished(folder, experiment == "pretrain")
        return PlannedRun(key, self._progress_name(base, run.name), done)

    def _progress_name(self, base: Path, name: str) -> str:
        """A run's name in the progress lines: its folder's path below the study root."""
        return (base / name).relative_to(self.root).as_posix()

    def plan(self) -> list[PlannedRun]:
        """Every run of `run`, in order, those whose output is complete marked done."""
        s = self.scale
        runs = [PlannedRun("demos", "demos", self._demos_done())]
        for seed in self.seeds:
            stage = self.planned("pretrain", self.pretrain_run(seed))
            fewshot = [(m, self.planned("fewshot", RunName(m.name, s.benchmark, task_set_label([t]), seed)))
                       for t in self.tasks for m in self.methods]  # fmt: skip
            stage.done = stage.done or all(r.done for m, r in fewshot if m.pretrained)  # see `pretrain_for`
            runs += [stage, *(r for _, r in fewshot)]
        runs[0].done = runs[0].done or _trains_nothing(runs)
        return runs

    def fit(
        self, experiment: str, config: str, run: RunName, overrides: list[str], root: Path | None = None,
        finished: Callable[[Path], bool] | None = None,
    ) -> Path:  # fmt: skip
        """One ``prise fit`` under ``<root or study root>/<experiment>``, skipped if finished
        (``finished``: default, its final checkpoint or evaluation is there), resumed if stopped;
        returns its run folder."""
        base = (root or self.root) / experiment
        folder = run_folder(base, run.name, resume=True)
        pretraining = experiment == "pretrain"
        done = finished or (lambda f: _finished(f, pretraining))
        args = [
            f"--trainer.default_root_dir={base}",
            f"--data.init_args.data_dir={self.scale.data_dir}",
            *overrides,
        ]
        cmd = [sys.executable, "-m", "prise.cli", "fit", "--config", config, *args]
        settings = run_settings(config, args)
        name = self._progress_name(base, run.name)
        if self._skip(folder, done, settings, name):
            return folder
        with RunLock(base, run.name) as lock:  # RunBusy while another study process trains it
            folder = run_folder(base, run.name, resume=True)
            if self._skip(folder, done, settings, name):  # finished meanwhile
                return folder
            resume = (folder / "checkpoints" / "last.ckpt").is_file()
            if self.devices > 1:
                cmd += [f"--trainer.devices={self.devices}", "--trainer.strategy=ddp"]
            if resume:
                cmd += ["--ckpt_path=last"]
                print(f"resume: {folder}")
            log = (
                self.root
                / "logs"
                / f"{base.relative_to(self.root).as_posix().replace('/', '-')}-{run.name}.log"
            )
            seconds = _run(cmd, log, lock.add_holder)
            folder = run_folder(base, run.name, resume=True)
            if not done(folder):
                raise RuntimeError(f"{folder}: the run ended without its final artifacts; see {log}")
            write_settings(folder, settings)
        self._report_progress(name, seconds, resume)
        self.save()
        return folder

    def _skip(self, folder: Path, done: Callable[[Path], bool], settings: dict, name: str) -> bool:
        """Whether the run is finished (then skipped); refuses one finished with other settings."""
        if not (folder.exists() and done(folder)):
            return False
        changes = settings_changes(folder, settings)
        if changes:
            raise RuntimeError(
                f"{folder}: finished with other settings than this study runs now ({'; '.join(changes)}); "
                "move the run away (another value of an ablation goes under "
                f"{self.root}/ablations/<name>-<value>/) or restore the settings"
            )
        print(f"skip (finished): {folder}")
        self._report_progress(name, 0.0, elsewhere=True)  # a line only if another process finished it
        return True

    def pretrain_run(self, seed: int) -> RunName:
        s = self.scale
        return RunName("pretrain", s.benchmark, task_set_label(list(s.pretrain_tasks)), seed)

    def stage1_path(self, seed: int, root: Path | None = None) -> Path:
        """Where the seed's stage-I checkpoint is (of the study, or of an ablation's ``root``),
        there or not."""
        run = self.pretrain_run(seed)
        return (
            run_folder((root or self.root) / "pretrain", run.name, resume=True) / "checkpoints" / STAGE1_CKPT
        )

    def stage1(self, seed: int, root: Path | None = None) -> Path | None:
        """The seed's finished stage-I checkpoint (of the study, or of an ablation's ``root``), or
        ``None`` while it is not there yet."""
        ckpt = self.stage1_path(seed, root)
        return ckpt if ckpt.is_file() else None

    def fewshot_done(self, method: str, task: str, seed: int, base: Path | None = None) -> bool:
        """Whether the few-shot run of ``method`` (its run name) on ``task`` is finished."""
        run = RunName(method, self.scale.benchmark, task_set_label([task]), seed)
        return self.planned("fewshot", run, base).done

    def pretrain_for(
        self,
        seed: int,
        dependents: Callable[[], bool],
        overrides: Sequence[str] = (),
        base: Path | None = None,
    ) -> Path:
        """`pretrain`, unless ``dependents()`` says every few-shot run needing this stage I is
        finished while its checkpoint is gone (the runs restored from an archive, see
        `prise.study.archive`): then nothing is trained again. Returns the run folder."""
        if self.stage1(seed, base) is None and dependents():
            print(f"skip (its few-shot runs are finished): {self.stage1_path(seed, base).parent.parent}")
            return self.stage1_path(seed, base).parent.parent
        return self.pretrain(seed, overrides, base).parent.parent

    def _fewshot_step(self, method: Method, task: str, seed: int) -> Path | None:
        """A `run` step: ``None`` while the seed's stage I is still training elsewhere."""
        if not method.pretrained:
            return self.fewshot_run(method, task, seed, None)
        if self.stage1(seed) is None and not self.fewshot_done(method.name, task, seed):
            return None
        return self.fewshot_run(method, task, seed, self.stage1_path(seed))

    def generate_once(self) -> None:
        """`generate` by one study process at a time (the others wait for it)."""
        while True:
            try:
                with RunLock(self.root, "demos"):
                    if self._demos_done():
                        self._report_progress("demos", 0.0, resumed=True)
                        return
                    self.generate()
                    return
            except RunBusy as busy:
                print(f"waiting: {busy}", flush=True)
                time.sleep(self.poll_s)

    def generate_if_needed(self, plan: Iterable[PlannedRun]) -> None:
        """`generate_once`, unless every run of ``plan`` but the demos is finished: a study
        restored from its archive (`prise.study.archive`) trains nothing, so it needs no demos."""
        if not _trains_nothing(plan):
            self.generate_once()

    def pretrain(self, seed: int, overrides: Sequence[str] = (), base: Path | None = None) -> Path:
        """Stage I + II of ``seed`` (every seed pretrains: its randomness is part of the result)."""
        s = self.scale
        tasks = list(s.pretrain_tasks)
        run = self.pretrain_run(seed)
        args = [f"--seed_everything={seed}", "--data.init_args.tasks=[" + ",".join(tasks) + "]", *overrides]
        return self.fit("pretrain", s.pretrain_config, run, args, base) / "checkpoints" / STAGE1_CKPT

    def fewshot_run(self, method: Method, task: str, seed: int, stage1: Path | None, overrides: Sequence[str] = (),
                    base: Path | None = None, finished: Callable[[Path], bool] | None = None) -> Path:  # fmt: skip
        """One few-shot run of ``method`` on ``task`` with training seed ``seed`` (``finished``:
        when it counts as done, see `fit`)."""
        args = [
            f"--seed_everything={seed}",
            f"--data.init_args.tasks=[{task}]",
            *method.overrides,
            *overrides,
        ]
        if method.pretrained:
            args.append(f"--model.init_args.pretrained={stage1}")
        run = RunName(method.name, self.scale.benchmark, task_set_label([task]), seed)
        return self.fit("fewshot", method.config, run, args, base, finished)

    def run(self) -> str | None:
        """Every step; returns the report (also written to ``<root>/report.md``).

        Several `prise-study` processes with the same arguments share the work: each takes the
        next run no other one holds (`RunLock`), runs needing a seed's stage-I checkpoint wait for
        it, and a process left with only runs others train stops (``None``): the last of them to
        finish writes the report.
        """
        start = time.perf_counter()
        self.progress = StudyProgress(
            self.plan(), self.root, self.scale.expected_s, partial(study_processes, self.root)
        )
        print(self.progress.announce(), flush=True)
        self.generate_if_needed(self.progress.runs.values())
        steps: list[Callable[[], Path | None]] = []
        for seed in self.seeds:
            pretrained = [(m.name, t) for t in self.tasks for m in self.methods if m.pretrained]
            finished = partial(
                lambda seed, runs: all(self.fewshot_done(*r, seed) for r in runs), seed, pretrained
            )
            steps.append(partial(self.pretrain_for, seed, finished))
            steps += [partial(self._fewshot_step, m, t, seed) for t in self.tasks for m in self.methods]
        done = share_work(steps, self.poll_s, leave_held=True)
        if done is None:
            print(left_to_others(self.root / "report.md"), flush=True)
            return None
        per_seed = 1 + len(self.tasks) * len(self.methods)
        stage1s = done[::per_seed]
        folders = [f for i, f in enumerate(done) if i % per_seed]
        text = report(folders, self.root / "report.md", self.scale.paper)
        minutes, seconds = divmod(int(time.perf_counter() - start), 60)
        print(f"\n{text}\n\nreport: {self.root / 'report.md'} (chart: {self.root / 'report.png'})")
        print(f"study wall time: {minutes} min {seconds} s")
        print("run folders (metrics.csv, config.yaml, plots/, eval/results.json, eval/videos/, wandb/):")
        for f in [*stage1s, *folders]:
            print(f"  {f}")
        print(
            "upload the offline wandb runs later with:  wandb sync " + f"{self.root}/*/*/wandb/offline-run-*"
        )
        return text

    def choose(self, name: str, values: Sequence[str] | None = None) -> str:
        """Pick the value of a tuned setting on pretraining tasks' validation data (see
        `prise.experiments.choices`); writes ``<root>/choices/<name>.md`` and returns it."""
        choice = CHOICES[name]
        ablation = choice.ablation
        leaked = sorted(set(choice.tasks) & (set(self.scale.fewshot_tasks) | set(self.tasks)))
        if leaked:
            raise ValueError(f"the {name} choice would train on held-out tasks {leaked}")
        method = next(m for m in self.scale.methods if m.name == ablation.method)
        self.generate()
        rows: dict[str, list[Path]] = {}
        for value in check_values(ablation, values or ablation.values):
            base = self.root / "choices" / f"{name}-{value}"
            rows[value] = []
            overrides = [*ablation.fewshot(value), *choice.overrides()]
            done = partial(choice_finished, choice=choice)
            for seed in self.seeds:
                stage1 = self.pretrain(seed) if method.pretrained else None
                rows[value] += [self.fewshot_run(method, task, seed, stage1, overrides, base, done)
                                for task in choice.tasks]  # fmt: skip
        text, _ = choice_table(choice, rows)
        out = self.root / "choices" / f"{name}.md"
        write_text_atomic(out, text + "\n")
        print(f"\n{text}\n\nwritten: {out}")
        return text
