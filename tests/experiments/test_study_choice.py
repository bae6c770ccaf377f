"""`prise-study --choose`: a tuned setting is picked on pretraining tasks' validation data, never
on a held-out task, and the table reads the runs' own metrics.csv."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from prise.cli.study import main
from prise.core.suites import HELDOUT5
from prise.experiments.choices import CHOICES, choice_finished, choice_table
from prise.experiments.plan import Plan
from prise.experiments.plan_builder import PlanBuilder
from prise.experiments.scales import SCALES
from prise.study.job import finished, fit_args
from prise.study.tables import write_table

ROOT = Path(__file__).parents[2]


def _write_metrics(folder: Path, rows: list[tuple[int, float | None]]) -> Path:
    folder.mkdir(parents=True)
    lines = ["step,train/loss,val/first_action_l1,val/chunk_l1"]
    lines += [
        f"{step},0.5,{'' if v is None else v},{'' if v is None else v}" for step, v in rows
    ]  # both metrics
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_a_choice_trains_only_on_pretraining_tasks_in_the_few_shot_shape(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"))
    plan = Plan(tmp_path / "study", ROOT, PlanBuilder(scale, [0]).choice("act_chunk", ["5", "10"]))
    choice = CHOICES["act_chunk"]
    runs = [j for j in plan.jobs if j.id.startswith("choices/")]
    assert len(runs) == 2 * len(choice.tasks) and all(j.needs == ("demos/pretrain",) for j in runs)
    for n, job in enumerate(runs):
        overrides = fit_args(plan, job)
        task = next(o for o in overrides if o.startswith("--data.init_args.tasks="))
        assert task.split("[")[1].rstrip("]") in choice.tasks and not any(t in task for t in HELDOUT5)
        assert "--trainer.callbacks=[]" in overrides  # no rollouts
        assert {"--data.init_args.max_demos_per_task=25", "--data.init_args.val_fraction=0.8"} <= set(
            overrides
        )
        assert job.id.split("/")[-1].startswith("act-")  # ACT's own runs
        assert not finished(tmp_path / job.id, job)
        _write_metrics(tmp_path / "study" / job.id, [(choice.steps - 1, (n + 1) / 10)])
        assert finished(tmp_path / "study" / job.id, job)  # by its metric, it has no results.json
    assert {o for j in runs for o in j.args if "chunk_size" in o} == {
        "--model.init_args.chunk_size=5",
        "--model.init_args.chunk_size=10",
    }
    text = write_table(plan, plan["tables/choice-act_chunk"])
    assert "Chosen: **act_chunk = 5**" in text  # its runs logged the lower values
    assert (tmp_path / "study" / "choices" / "act_chunk.md").read_text().strip() == text


def test_a_choice_refuses_to_train_on_a_held_out_task(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path), fewshot_tasks=("assembly-v3",))
    with pytest.raises(ValueError, match="held-out tasks \\['assembly-v3'\\]"):
        PlanBuilder(scale, [0]).choice("act_chunk", ["5"])


def test_the_table_takes_each_runs_last_value_and_the_lowest_mean(tmp_path: Path) -> None:
    choice = dataclasses.replace(CHOICES["act_chunk"], steps=100)
    a = _write_metrics(tmp_path / "a", [(49, 0.9), (60, None), (99, 0.30)])
    b = _write_metrics(tmp_path / "b", [(99, 0.10)])
    c = _write_metrics(tmp_path / "c", [(99, 0.25)])
    d = _write_metrics(tmp_path / "d", [(99, 0.20)])
    e = _write_metrics(tmp_path / "e0", [(49, 0.01)])  # still training: shown, not chosen
    text, chosen = choice_table(choice, {"3": [a, b], "8": [c, d], "15": [e, d]})
    assert chosen == "3"  # mean 0.20 < 0.225, though its first run is the worst
    assert "| 3 | 0.3000 | 0.1000 | 0.2000 |" in text and "| 8 | 0.2500 | 0.2000 | 0.2250 |" in text
    assert "| 15 | (0.0100 at step 49) | 0.2000 | - |" in text
    assert choice_finished(a, choice.metric, choice.steps)
    assert not choice_finished(
        _write_metrics(tmp_path / "e", [(49, 0.5)]), choice.metric, 100
    )  # stopped half way
    assert not choice_finished(tmp_path / "missing", choice.metric, 100)


def test_choose_and_ablation_are_separate(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cpu", "--choose", "act_chunk", "--ablation", "act_chunk"]) == 1
    assert "give one" in capsys.readouterr().err


def _write_curve(folder: Path, values: dict[int, float]) -> Path:
    """A metrics.csv with a validation row after each of ``values``' steps (1-based counts)."""
    return _write_metrics(folder, [(steps - 1, v) for steps, v in values.items()])


def test_the_budget_choice_trains_both_methods_at_each_lr_on_pretraining_tasks(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"))
    plan = Plan(tmp_path / "study", ROOT, PlanBuilder(scale, [0]).choice("fewshot_budget"))
    runs = [j for j in plan.jobs if j.id.startswith("choices/")]
    # 2 learning rates x 2 methods x 2 tasks, each from seed 0's stage I, which the study reuses
    assert len(runs) == 8
    assert {j.id.split("/")[-1].split("-metaworld")[0] for j in runs} == {"prise", "bc_pretrained"}
    assert all(j.stage1_of == "pretrain/pretrain-metaworld-mt45-s0" for j in runs)
    for job in runs:
        overrides = fit_args(plan, job)
        assert "--trainer.max_steps=10000" in overrides and "--trainer.val_check_interval=1000" in overrides
        assert not any(t in o for o in overrides for t in HELDOUT5)
    assert {o for j in runs for o in j.args if o.startswith("--model.init_args.lr=")} == {
        "--model.init_args.lr=0.0001",
        "--model.init_args.lr=0.0003",
    }
    assert plan["tables/stage1-epochs"].needs == ("pretrain/pretrain-metaworld-mt45-s0",)


def test_the_budget_is_the_value_and_step_of_the_lowest_normalized_mean(tmp_path: Path) -> None:
    choice = dataclasses.replace(CHOICES["fewshot_budget"], steps=3000)
    # two runs per value (say PRISE and BC on one task) on different scales: normalizing each by
    # its own lowest keeps BC's larger L1 from deciding alone
    fast = [
        _write_curve(tmp_path / "fast" / "prise", {1000: 0.10, 2000: 0.05, 3000: 0.06}),
        _write_curve(tmp_path / "fast" / "bc", {1000: 2.0, 2000: 1.2, 3000: 1.1}),
    ]
    slow = [
        _write_curve(tmp_path / "slow" / "prise", {1000: 0.20, 2000: 0.08, 3000: 0.07}),
        _write_curve(tmp_path / "slow" / "bc", {1000: 3.0, 2000: 1.0, 3000: 1.05}),
    ]
    unfinished = [
        _write_curve(tmp_path / "u" / "prise", {1000: 0.01}),
        _write_curve(tmp_path / "u" / "bc", {1000: 0.1}),
    ]
    text, chosen = choice_table(choice, {"0.0003": fast, "0.0001": slow, "0.001": unfinished})
    # lowest: prise 0.05 (fast@2000), bc 1.0 (slow@2000); fast@2000 = (1 + 1.2) / 2 = 1.1 is lowest
    assert chosen == "0.0003@2000"
    assert "| 0.0003 | 2.000 | 1.100 | 1.150 |" in text and "| 0.0001 | 3.500 | 1.300 | 1.225 |" in text
    assert "| 0.001 | - | - | - | (not finished)" in text
    assert "| bc | 1.0000 | 0.0001, 2,000 |" in text and "| prise | 0.0500 | 0.0003, 2,000 |" in text


def test_the_stage1_budget_is_seed_0s_lowest_validation_epoch(tmp_path: Path) -> None:
    from prise.experiments.stage1_budget import stage1_curve_table

    def run(name: str, losses: list[float]) -> Path:
        folder = tmp_path / name
        folder.mkdir()
        rows = ["step,epoch,train/loss,val/loss,val/loss_act_decode"]
        for e, loss in enumerate(losses):
            rows += [f"{e * 100 + 50},{e},1.0,,", f"{e * 100 + 99},{e},,{loss},{loss / 10}"]
        (folder / "metrics.csv").write_text("\n".join(rows) + "\n")
        return folder

    text, chosen = stage1_curve_table({1: run("s1", [0.5, 0.3, 0.2]), 0: run("s0", [0.5, 0.2, 0.25])})
    assert chosen == 2  # seed 0's lowest, though seed 1 still fell at epoch 3
    assert "| 0 | 0.5000 (0.0500) | 0.2000 (0.0200) | 0.2500 (0.0250) | 2 | - |" in text
    assert "| 1 | 0.5000 (0.0500) | 0.3000 (0.0300) | 0.2000 (0.0200) | 3 | - |" in text
    assert stage1_curve_table({0: tmp_path / "none"})[1] is None
    # the wall minutes, marked where the timing covers only a resumed part of the steps (its last: 299)
    timing = {"total": {"wall": 600.0, "counts": {"train_steps": 100}}}
    (tmp_path / "s1" / "timing.json").write_text(json.dumps(timing))
    timing["total"]["counts"]["train_steps"] = 299
    (tmp_path / "s0" / "timing.json").write_text(json.dumps(timing))
    text, _ = stage1_curve_table({0: tmp_path / "s0", 1: tmp_path / "s1"})
    assert "| 2 | 10.0 |" in text and "| 3 | 10.0 (timed: 100 of 299 steps) |" in text


def test_the_token_decoder_choice_trains_fast_and_bins_at_each_size_resumably(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu_representations"], root=str(tmp_path / "study"))
    plan = Plan(tmp_path / "study", ROOT, PlanBuilder(scale, [0]).choice("token_decoder"))
    runs = [j for j in plan.jobs if j.id.startswith("choices/")]
    assert len(runs) == 2 * 2 * 2  # 2 sizes x (FAST, bins) x 2 pretraining tasks
    assert {j.id.split("/")[-1].split("-metaworld")[0] for j in runs} == {"fast", "bins"}
    assert all(j.stage1_of == "pretrain/pretrain-metaworld-mt45-s0" for j in runs)  # the seed's own G
    sizes = set()
    for job in runs:
        overrides = fit_args(plan, job)
        assert "--model.init_args.representation=" + job.id.split("/")[-1].split("-")[0] in overrides
        assert "--checkpoint.every_n_train_steps=2500" in overrides  # a killed run resumes
        assert not any(t in o for o in overrides for t in HELDOUT5)
        sizes.add(
            tuple(
                o for o in overrides if o.startswith(("--model.init_args.width=", "--model.init_args.depth="))
            )
        )
    assert sizes == {
        ("--model.init_args.width=64", "--model.init_args.depth=1"),
        ("--model.init_args.width=128", "--model.init_args.depth=2"),
    }
    # the choices already run keep their settings: checkpoints only at their end
    assert "--checkpoint.every_n_train_steps=10000" in CHOICES["act_chunk"].overrides()


@pytest.mark.parametrize("bad", ["64", "63x1", "64x0", "wide"])
def test_a_bad_token_decoder_size_is_named(bad: str) -> None:
    with pytest.raises(ValueError, match=f"--values '{bad}' is not a valid token_decoder.*WIDTHxDEPTH"):
        PlanBuilder(SCALES["cpu_representations"], [0]).choice("token_decoder", [bad])


def test_the_table_shows_each_values_mean_curve_beside_the_last_value(tmp_path: Path) -> None:
    choice = dataclasses.replace(CHOICES["token_decoder"], steps=100)
    small = [
        _write_metrics(tmp_path / "s0", [(49, 0.02), (99, 0.04)]),
        _write_metrics(tmp_path / "s1", [(49, 0.04), (99, 0.06)]),
    ]
    large = [
        _write_metrics(tmp_path / "l0", [(49, 0.05), (99, 0.03)]),
        _write_metrics(tmp_path / "l1", [(49, 0.07), (99, 0.03)]),
    ]
    text, chosen = choice_table(choice, {"64x1": small, "128x2": large})
    assert chosen == "128x2"  # by the last validation (0.03 < 0.05), though 64x1 was lower earlier
    assert "| token_decoder \\ steps | 50 | 100 |" in text
    assert "| 64x1 | 0.0300 | 0.0500 |" in text and "| 128x2 | 0.0600 | 0.0300 |" in text
    # one column per run, named by method and task (FAST then bins, as the plan orders them)
    head = "| token_decoder | fast peg-insert-side | fast assembly | bins peg-insert-side | bins assembly |"
    assert head + " mean |" in choice_table(choice, {"64x1": small * 2, "128x2": large * 2})[0]


def test_a_study_over_fewer_seeds_keeps_every_finished_pretraining_in_the_stage1_table(
    tmp_path: Path,
) -> None:
    # seeds 0-7's stage Is are archived; a later study over seeds 0-1 (BC from scratch at 4 seeds,
    # say) must not rewrite the table with its own two rows
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"))
    plan = Plan(tmp_path / "study", ROOT, PlanBuilder(scale, [0, 1]).study())
    job = plan["tables/stage1-epochs"]
    pretrain = tmp_path / "study" / "pretrain"
    for seed, finished_run in [(0, True), (1, True), (5, True), (6, False)]:
        folder = pretrain / f"pretrain-metaworld-mt45-s{seed}"
        folder.mkdir(parents=True)
        (folder / "metrics.csv").write_text("step,epoch,val/loss\n99,0,0.25\n")
        if finished_run:
            (folder / "study_settings.json").write_text("{}")
    text = write_table(plan, job)
    rows = [
        line.split(" | ")[0] for line in text.splitlines() if line.startswith("| ") and "epoch" not in line
    ]
    assert rows == ["| 0", "| 1", "| 5"]  # the finished seed 5 stays; the unfinished seed 6 is not a row
    # a stage I retrained beside its record (``-s0-1``, as on a fresh machine) does not replace the
    # record's curve or wall time in the table
    timing = lambda wall: json.dumps({"total": {"wall": wall, "counts": {"train_steps": 99}}})  # noqa: E731
    (pretrain / "pretrain-metaworld-mt45-s0" / "timing.json").write_text(timing(600.0))
    rerun = pretrain / "pretrain-metaworld-mt45-s0-1"
    (rerun / "checkpoints").mkdir(parents=True)
    (rerun / "checkpoints" / "prise_stage1.ckpt").write_bytes(b"")
    (rerun / "metrics.csv").write_text("step,epoch,val/loss\n99,0,0.5\n")
    (rerun / "timing.json").write_text(timing(1800.0))
    (rerun / "study_settings.json").write_text("{}")
    assert "| 0 | 0.2500 (nan) | 1 | 10.0 |" in write_table(plan, job)


def test_a_study_over_some_methods_reports_every_finished_run_of_its_root(tmp_path: Path) -> None:
    # BC from scratch's study after the main one: its report.md (archived as the root's) must still
    # hold the main study's runs, not only its own
    from tests.report.test_report import _results

    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"))
    plan = Plan(tmp_path / "study", ROOT, PlanBuilder(scale, [0], methods=["bc_scratch"]).study())
    fewshot = tmp_path / "study" / "fewshot"
    _results(fewshot / "bc_scratch-metaworld-box-close-s0", "bc_scratch", 0, [{"box-close-v3": 0.25}])
    _results(fewshot / "prise-metaworld-box-close-s0", "prise", 0, [{"box-close-v3": 0.75}])
    text = write_table(plan, plan["tables/report"])
    assert "| BC scratch |" in text and "| PRISE |" in text


def test_a_study_of_scratch_methods_plans_no_stage_one() -> None:
    # BC and ACT from scratch read no stage-I checkpoint: pretraining for them wastes half an hour a seed
    scratch = {job.id for job in PlanBuilder(SCALES["cpu"], [0, 1], methods=["bc_scratch", "act"]).study()}
    assert not any(job.startswith("pretrain/") for job in scratch)
    assert "demos/pretrain" not in scratch and "demos/fewshot" in scratch  # MT45's demos: none read them
    assert "tables/stage1-epochs" not in scratch and "tables/report" in scratch
    assert len([job for job in scratch if job.startswith("fewshot/")]) == 2 * 2 * len(HELDOUT5)
    mixed = {job.id for job in PlanBuilder(SCALES["cpu"], [0, 1], methods=["bc_scratch", "prise"]).study()}
    assert {"pretrain/pretrain-metaworld-mt45-s0", "pretrain/pretrain-metaworld-mt45-s1"} <= mixed
    assert "tables/stage1-epochs" in mixed
