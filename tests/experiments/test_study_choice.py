"""`prise-study --choose`: a tuned setting is picked on pretraining tasks' validation data, never
on a held-out task, and the table reads the runs' own metrics.csv."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from prise.cli.study import main
from prise.core.suites import HELDOUT5
from prise.experiments.choices import CHOICES, choice_finished, choice_table
from prise.experiments.plan import Plan, PlanBuilder
from prise.experiments.scales import SCALES
from prise.study.job import finished, fit_args
from prise.study.tables import write_table

ROOT = Path(__file__).parents[2]


def _write_metrics(folder: Path, rows: list[tuple[int, float | None]]) -> Path:
    folder.mkdir(parents=True)
    lines = ["step,train/loss,val/first_action_l1"]
    lines += [f"{step},0.5,{'' if v is None else v}" for step, v in rows]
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
