"""`prise-report`: results.json files -> the method x task table (mean ± std over seeds) and a chart."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from prise.cli.report import main
from prise.report.tables import report


def _results(
    folder: Path,
    method: str,
    seed: int,
    evals: list[dict[str, float]],
    finished: bool = True,
    episodes: int = 10,
) -> None:
    """A results.json as RolloutEvaluation writes it: one evaluation per dict of task -> rate."""
    evaluations = [
        {
            "epoch": i,
            "step": 10 * (i + 1),
            "mean_success": sum(e.values()) / len(e),
            "tasks": {
                t: {
                    "success_rate": r,
                    "episodes": episodes,
                    "successes": round(episodes * r),
                    "mean_length": 100.0,
                }
                for t, r in e.items()
            },
        }
        for i, e in enumerate(evals)
    ]
    data = {
        "method": method,
        "seed": seed,
        "episodes_per_task": episodes,
        "eval_seed": 1000,
        "finished": finished,
        "final_mean_success": evaluations[-1]["mean_success"],
        "best_mean_success": max(e["mean_success"] for e in evaluations),
        "evaluations": evaluations,
    }
    (folder / "eval").mkdir(parents=True)
    (folder / "eval" / "results.json").write_text(json.dumps(data))


def test_table_has_best_and_final_mean_and_std_over_seeds(tmp_path: Path) -> None:
    _results(tmp_path / "a", "prise", 0, [{"t1-v3": 0.4}, {"t1-v3": 0.8}, {"t1-v3": 0.6}])
    _results(tmp_path / "b", "prise", 1, [{"t1-v3": 0.2}, {"t1-v3": 0.4}], finished=False)  # still running
    _results(tmp_path / "c", "bc_scratch", 0, [{"t1-v3": 0.1}] * 3)
    text = report([tmp_path], tmp_path / "out" / "report.md")
    lines = text.splitlines()
    assert lines[0] == "| method | t1 | mean | seeds |"
    # best: 0.8 and 0.4 -> 60 ± 20; final: 0.6 and 0.4 -> 50 ± 10
    assert lines[2] == "| BC scratch | 10.0 / 10.0 | **10.0 / 10.0** | 1 |"
    assert lines[3] == "| PRISE | 60.0 ± 20.0 / 50.0 ± 10.0 | **60.0 ± 20.0 / 50.0 ± 10.0** | 2 |"
    assert (tmp_path / "out" / "report.md").read_text().startswith(lines[0])
    assert Image.open(tmp_path / "out" / "report.png").size[0] > 100


def test_best_checkpoint_is_the_best_mean_over_tasks(tmp_path: Path) -> None:
    # one multitask run: the second evaluation has the best mean, though t2 peaked in the first
    _results(
        tmp_path / "m", "prise", 0, [{"t1": 0.0, "t2": 0.9}, {"t1": 1.0, "t2": 0.5}, {"t1": 0.2, "t2": 0.2}]
    )
    row = report([tmp_path]).splitlines()[2]
    assert row == "| PRISE | 100.0 / 20.0 | 50.0 / 20.0 | **75.0 / 20.0** | 1 |"


def test_bad_input_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "missing")]) == 1
    assert "missing: no such run folder" in capsys.readouterr().err
    (tmp_path / "r" / "eval").mkdir(parents=True)
    (tmp_path / "r" / "eval" / "results.json").write_text('{"method": "prise"}')
    assert main([str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err
    assert "results.json: not a results file of schema versions [1, 2]" in err and "evaluations" in err


def test_the_paper_column_and_act_rows(tmp_path: Path) -> None:
    _results(tmp_path / "a", "act_pretrained", 0, [{"t1-v3": 0.5}])
    _results(tmp_path / "b", "prise", 0, [{"t1-v3": 0.7}])
    _results(tmp_path / "c", "bc_pretrained_frozen", 0, [{"t1-v3": 0.3}])
    lines = report([tmp_path], paper="metaworld").splitlines()
    assert lines[0] == "| method | t1 | mean | seeds | paper |"
    assert lines[2:5] == [
        "| BC pretrained (frozen) | 30.0 / 30.0 | **30.0 / 30.0** | 1 | - |",  # not in the paper's table
        "| ACT pretrained | 50.0 / 50.0 | **50.0 / 50.0** | 1 | 59.3 |",
        "| PRISE | 70.0 / 70.0 | **70.0 / 70.0** | 1 | 66.8 |",
    ]


def test_libero_tables_stay_readable(tmp_path: Path) -> None:
    ninety = {f"KITCHEN_SCENE{i}_open_the_top_drawer": 0.5 for i in range(12)}  # > 10 tasks: mean only
    _results(tmp_path / "m", "prise", 0, [ninety])
    lines = report([tmp_path / "m"], paper="libero90").split("\n\n")[0].splitlines()
    assert (
        lines[0] == "| method | mean | seeds | paper |"
        and lines[2] == "| PRISE | **50.0 / 50.0** | 1 | 54.2 |"
    )
    long = {"LIVING_ROOM_SCENE2_put_both_in_the_basket": 0.2, "STUDY_SCENE1_pick_up_the_book": 0.6}
    _results(tmp_path / "f", "act", 0, [long])
    text = report([tmp_path / "f"], paper="libero10")
    assert text.splitlines()[0] == "| method | t1 | t2 | mean | seeds | paper |"
    assert "t1: LIVING_ROOM_SCENE2_put_both_in_the_basket; t2: STUDY_SCENE1_pick_up_the_book." in text


def test_a_mean_over_fewer_tasks_says_so(tmp_path: Path) -> None:
    _results(tmp_path / "a", "act", 0, [{"t1-v3": 0.5}])
    _results(tmp_path / "b", "act", 0, [{"t2-v3": 0.1}])
    _results(tmp_path / "c", "prise", 0, [{"t1-v3": 0.7}])  # a study still running: t2 not done yet
    lines = report([tmp_path]).splitlines()
    assert lines[2] == "| ACT | 50.0 / 50.0 | 10.0 / 10.0 | **30.0 / 30.0** | 1 |"
    assert lines[3] == "| PRISE | 70.0 / 70.0 | - / - | **70.0 / 70.0** (1 of 2 tasks) | 1 |"


def test_out_remakes_a_report_but_never_overwrites_a_foreign_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _results(tmp_path / "runs" / "a", "prise", 0, [{"t1-v3": 0.4}, {"t1-v3": 0.8}])
    runs, out = str(tmp_path / "runs"), tmp_path / "out" / "report.md"
    assert main([runs, "--out", str(out)]) == 0
    first = out.read_text()
    assert main([runs, "--out", str(out)]) == 0 and out.read_text() == first  # a report is remade
    notes = tmp_path / "notes.md"
    notes.write_text("my notes\n")
    assert main([runs, "--out", str(notes)]) == 1
    assert notes.read_text() == "my notes\n" and not (tmp_path / "notes.png").exists()
    assert "notes.md: exists and is not a prise-report report" in capsys.readouterr().err
    (tmp_path / "plot_tasks.png").write_bytes(b"mine")  # a figure's name taken, no report beside it
    assert main([runs, "--out", str(tmp_path / "plot.md")]) == 1
    assert (tmp_path / "plot_tasks.png").read_bytes() == b"mine" and not (tmp_path / "plot.md").exists()
    assert "plot_tasks.png, which no report links" in capsys.readouterr().err
    assert main([runs, "--out", str(tmp_path)]) == 1  # a folder: names the file to give instead
    assert "is a folder; give the markdown file to write" in capsys.readouterr().err


def test_the_mean_holds_only_seeds_that_finished_every_task(tmp_path: Path) -> None:
    # seed 0 has both tasks; seed 1 only the easy one so far: averaging its one task would lift the mean
    _results(tmp_path / "a", "bc_scratch", 0, [{"t1-v3": 0.2}])
    _results(tmp_path / "b", "bc_scratch", 0, [{"t2-v3": 0.4}])
    _results(tmp_path / "c", "bc_scratch", 1, [{"t1-v3": 0.9}])
    _results(tmp_path / "d", "act", 0, [{"t1-v3": 0.5}])  # no seed of ACT has both tasks yet
    _results(tmp_path / "e", "act", 1, [{"t2-v3": 0.1}])
    text = report([tmp_path])
    lines = text.splitlines()
    assert lines[2] == "| BC scratch | 55.0 ± 35.0 / 55.0 ± 35.0 | 40.0 / 40.0 | **30.0 / 30.0** | 1 of 2 |"
    assert (
        lines[3] == "| ACT | 50.0 / 50.0 | 10.0 / 10.0 | **30.0 ± 20.0 / 30.0 ± 20.0**"
        " (no seed has all 2 tasks yet) | 2 |"
    )
    assert 'seeds "k of n": k of the n seeds with runs so far' in text


def test_seeds_reads_every_method_on_the_same_seeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for seed, rate in [(0, 0.4), (1, 0.6), (2, 1.0)]:  # PRISE ran a third seed, BC did not
        _results(tmp_path / f"prise-{seed}", "prise", seed, [{"t1-v3": rate}])
    for seed in (0, 1):
        _results(tmp_path / f"bc-{seed}", "bc_scratch", seed, [{"t1-v3": 0.5}])
    every = report([tmp_path], reps=200)
    assert "| PRISE | 66.7 ± 24.9 / 66.7 ± 24.9 | **66.7 ± 24.9 / 66.7 ± 24.9** | 3 |" in every
    assert "5 runs (seeds 0-2);" in every
    same = report([tmp_path], reps=200, seeds=[0, 1])
    assert "| PRISE | 50.0 ± 10.0 / 50.0 ± 10.0 | **50.0 ± 10.0 / 50.0 ± 10.0** | 2 |" in same
    assert "4 runs (seeds 0, 1);" in same
    with pytest.raises(ValueError, match=r"--seeds 5: no run of it under"):
        report([tmp_path], reps=200, seeds=[0, 5])
    assert main([str(tmp_path), "--reps", "200", "--seeds", "0", "1"]) == 0
    assert "4 runs (seeds 0, 1);" in capsys.readouterr().out
    assert main([str(tmp_path), "--seeds", "7"]) == 1
    assert "--seeds 7: no run of it under" in capsys.readouterr().err
