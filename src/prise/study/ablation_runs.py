"""Running one of the paper's ablations (`prise.experiments.ablations`) as part of a `Study`.

    prise-study cpu --ablation horizon --seeds 0 1

Per value and seed: its stage I (the main study's where the value leaves stage I alone), for a
vocabulary size a stage II of its own on that stage I (`prise tokenize`), then the ablated method on
each held-out task. Like the main study, several processes with the same arguments share the work
(`prise.study.lock.share_work`); each run's wall time goes to ``<root>/ablations/timings.json``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from prise.core.atomic_write import write_text_atomic
from prise.experiments.ablations import ABLATIONS, Ablation, ablation_table, check_values
from prise.experiments.scales import Method
from prise.study.lock import RunLock, left_to_others, share_work, study_processes
from prise.study.progress import PlannedRun, StudyProgress
from prise.training.tokenize_checkpoint import tokenize
from prise.training.tracking.run_naming import RunName, task_set_label

if TYPE_CHECKING:
    from prise.study.study import Study


def ablation_plan(study: Study, name: str, values: Sequence[str] | None = None) -> list[PlannedRun]:
    """Every run the ablation needs: per value and seed its stage I and its few-shot runs, timing
    keys ``<ablation>:<kind>``; the default value's are the main study's runs (keys ``pretrain``
    and the method's), as is the stage I of a value that leaves stage I alone. A stage I whose
    few-shot runs are all finished counts as done (`Study.pretrain_for` does not train it)."""
    ablation = ABLATIONS[name]
    default = study.scale.ablation_defaults.get(name, ablation.default)
    values = check_values(ablation, values or ablation.values)
    runs: dict[str, PlannedRun] = {}
    stages: dict[str, list[PlannedRun]] = {}  # a stage I's name -> the few-shot runs on it
    for value in values:
        base = None if value == default else _value_root(study, name, value)
        kind = "" if value == default else f"{name}:"
        method = ablation.method if ablation.run_method is None else ablation.run_method(value)
        own_stage = _stage_root(study, ablation, value, default) is not None
        for seed in study.seeds:
            stage = study.planned("pretrain", study.pretrain_run(seed), base if own_stage else None,
                                  kind if own_stage else "")  # fmt: skip
            fewshot = [study.planned("fewshot", RunName(method, study.scale.benchmark, task_set_label([t]), seed),
                                     base, kind) for t in study.tasks]  # fmt: skip
            runs.setdefault(stage.name, stage)
            stages.setdefault(stage.name, []).extend(fewshot)
            runs.update((r.name, r) for r in fewshot)
    for stage_name, fewshot in stages.items():
        runs[stage_name].done = runs[stage_name].done or all(r.done for r in fewshot)
    return list(runs.values())


def ablation_progress(study: Study, name: str, values: Sequence[str] | None = None) -> StudyProgress:
    """Progress of an ablation's runs; until it has timings of its own, a run is expected to
    take the main study's median of its kind."""
    main = StudyProgress([], study.root, study.scale.expected_s)  # its timings only
    plan = ablation_plan(study, name, values)
    method = ABLATIONS[name].method
    expected = {}
    for run in plan:
        kind = run.key.rpartition(":")[2]
        if (seconds := main.expected(kind) or main.expected(method)) is not None:
            expected[run.key] = seconds
    return StudyProgress(plan, study.root / "ablations", expected, partial(study_processes, study.root))


def ablate(study: Study, name: str, values: Sequence[str] | None = None) -> str | None:
    """Every run of the ablation (shared with other study processes), then its table, written to
    ``<root>/ablations/<name>.md`` and returned; ``None`` when this process left the last runs to
    the processes training them (the last of them writes the table)."""
    ablation = ABLATIONS[name]
    values = check_values(ablation, values or ablation.values)
    default = study.scale.ablation_defaults.get(name, ablation.default)
    method = next((m for m in study.scale.methods if m.name == ablation.method), None)
    if method is None:
        raise ValueError(
            f"this scale has no {ablation.method} method to ablate; it has {[m.name for m in study.scale.methods]}"
        )
    run_name = ablation.run_method or (lambda v: ablation.method)
    study.progress = ablation_progress(study, name, values)
    print(study.progress.announce(), flush=True)
    study.generate_if_needed(study.progress.runs.values())
    stage_roots = {v: _stage_root(study, ablation, v, default) for v in values}
    steps: list[Callable[[], Path | None]] = []
    rows: dict[str, list[int]] = {}  # value -> the steps of its few-shot runs
    bases = {v: None if v == default else _value_root(study, name, v) for v in values}  # None: the main runs
    for value in values:
        runs_as = method if ablation.run_method is None else replace(method, name=ablation.run_method(value))
        stage_overrides = ablation.pretrain(value) if stage_roots[value] is not None else []
        base = bases[value]
        # every value's runs on this stage I (the main one serves all values that leave it alone)
        sharing = [(run_name(v), bases[v]) for v in values if stage_roots[v] == stage_roots[value]]
        for seed in study.seeds:
            finished = partial(lambda seed, sharing: all(study.fewshot_done(m, t, seed, b) for m, b in sharing for t in study.tasks), seed, sharing)  # fmt: skip
            steps.append(partial(study.pretrain_for, seed, finished, stage_overrides, stage_roots[value]))
            for task in study.tasks:
                rows.setdefault(value, []).append(len(steps))
                steps.append(partial(_fewshot_step, study, ablation, value, base, stage_roots[value], runs_as, task, seed))  # fmt: skip
    out = study.root / "ablations" / f"{name}.md"
    done = share_work(steps, study.poll_s, leave_held=True)
    if done is None:
        print(left_to_others(out), flush=True)
        return None
    zetas = {
        v: [z for seed in study.seeds for z in _zeta(study.stage1_path(seed, stage_roots[v]))] for v in values
    }
    text = ablation_table(
        name, ablation.about, {v: [done[i] for i in idx] for v, idx in rows.items()}, ablation.method,
        zetas if ablation.method == "prise" else None,
    )  # fmt: skip
    write_text_atomic(out, text + "\n")
    print(f"\n{text}\n\nwritten: {out}")
    return text


def _value_root(study: Study, name: str, value: str) -> Path:
    """Where a value's own runs go: beside the main study's, never over them."""
    return study.root / "ablations" / f"{name}-{value}"


def _stage_root(study: Study, ablation: Ablation, value: str, default: str) -> Path | None:
    """The root of the stage I a value's runs use: its own where it changes stage I, else ``None``
    (the main study's)."""
    return _value_root(study, ablation.name, value) if value != default and ablation.pretrain(value) else None


def _fewshot_step(
    study: Study, ablation: Ablation, value: str, base: Path | None, stage_root: Path | None,
    method: Method, task: str, seed: int,
) -> Path | None:  # fmt: skip
    """One few-shot run of a value under ``base`` (``None``: the main study's run) on the stage I
    under ``stage_root``; ``None`` while that stage I is still training elsewhere."""
    stage1 = study.stage1(seed, stage_root)
    if study.fewshot_done(method.name, task, seed, base):  # its stage I may be gone (restored results)
        stage1 = study.stage1_path(seed, stage_root)
        if ablation.vocab_size and base is not None:
            stage1 = _vocabulary_path(base, seed, value)
    elif stage1 is None:
        return None
    elif ablation.vocab_size and base is not None:
        stage1 = _vocabulary(stage1, int(value), _vocabulary_path(base, seed, value))
    return study.fewshot_run(method, task, seed, stage1, ablation.fewshot(value), base)


def _vocabulary_path(base: Path, seed: int, value: str) -> Path:
    return base / f"stage1-s{seed}-vocab{value}.ckpt"


def _vocabulary(stage1: Path, vocab_size: int, out: Path) -> Path:
    """Stage II of ``vocab_size`` on a stage-I checkpoint, built once (by one process at a time)."""
    if out.is_file():
        return out
    with RunLock(out.parent, out.name):  # RunBusy while another study process builds it
        if out.is_file():  # built meanwhile
            return out
        out.parent.mkdir(parents=True, exist_ok=True)
        target, stats = tokenize(stage1, vocab_size, out=out)
        print(f"vocabulary |V| = {stats['vocab_size']}: {target}")
        return target


def _zeta(stage1: Path) -> list[float]:
    """The code-collapse zeta stage II logged for a stage-I checkpoint's run (none if absent; the
    checkpoint itself need not be there)."""
    try:
        zeta = json.loads((stage1.parent.parent / "skill_vocabulary_stats.json").read_text()).get("zeta")
    except (OSError, json.JSONDecodeError):
        return []
    return [float(zeta)] if zeta is not None else []
