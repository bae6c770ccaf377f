"""A chunk planner's rollouts count the chunks they planned and those that decoded from malformed
token sequences (issue 33): the counts go through results.json and into the report's table."""

from __future__ import annotations

import json
from pathlib import Path

from prise.eval.results import Evaluation, ResultsFile, TaskResult
from prise.report.tables import report


def _run(folder: Path, method: str, seed: int, plans: tuple[int, int] | None) -> None:
    rows = [(0, True, 50), (1, False, 80)]
    evaluations = [Evaluation(i, 10 * (i + 1), {"t1-v3": TaskResult.of(rows, plans)}) for i in range(2)]
    results = ResultsFile(method, seed, 2, 1000, True, evaluations)
    results.representation = {"tokens_per_step": 0.5, "reconstruction_l1": 0.1, "steps": 100}
    results.write(folder / "eval" / "results.json")


def test_plan_counts_round_trip_and_are_absent_for_a_policy_that_plans_none(tmp_path: Path) -> None:
    _run(tmp_path / "fast-0", "fast", 0, (20, 3))
    _run(tmp_path / "prise-0", "prise", 0, None)
    written = json.loads((tmp_path / "fast-0" / "eval" / "results.json").read_text())
    assert written["evaluations"][0]["tasks"]["t1-v3"] == {
        "success_rate": 0.5,
        "episodes": 2,
        "successes": 1,
        "mean_length": 65.0,
        "plans": 20,
        "malformed_plans": 3,
    }
    task = ResultsFile.read(tmp_path / "fast-0" / "eval" / "results.json").evaluations[1].tasks["t1-v3"]
    assert (task.plans, task.malformed_plans) == (20, 3)
    other = json.loads((tmp_path / "prise-0" / "eval" / "results.json").read_text())
    assert set(other["evaluations"][0]["tasks"]["t1-v3"]) == {
        "success_rate",
        "episodes",
        "successes",
        "mean_length",
    }


def test_the_report_sums_the_counted_runs_and_says_where_some_did_not(tmp_path: Path) -> None:
    _run(tmp_path / "fast-0", "fast", 0, (20, 3))  # 2 evaluations: 6 of 40
    _run(tmp_path / "fast-1", "fast", 1, (30, 0))  # 0 of 60
    _run(tmp_path / "bins-0", "bins", 0, (10, 1))  # 2 of 20
    _run(tmp_path / "bins-1", "bins", 1, None)  # from before the count
    _run(tmp_path / "prise-0", "prise", 0, None)
    rows = {
        line.split(" | ")[0][2:]: line.split(" | ")[3]
        for line in report([tmp_path], reps=200).splitlines()
        if line.startswith("| ") and "0.500" in line
    }
    assert rows == {"FAST": "6.0", "bins": "10.0 (1 of 2 runs)", "PRISE": "-"}


def test_prise_eval_shows_the_counts_only_for_a_chunk_planner() -> None:
    from prise.cli.eval import table

    rows = [(0, True, 50), (1, False, 80)]
    planned = table(Evaluation(0, 10, {"t1-v3": TaskResult.of(rows, (20, 3))}, "eval")).splitlines()
    assert planned[0].endswith("| mean length | malformed plans |") and planned[2].endswith(
        "| 65.0 | 3 of 20 |"
    )
    assert "malformed" not in table(Evaluation(0, 10, {"t1-v3": TaskResult.of(rows)}, "eval"))


def _gather_on_rank(rank: int, store: str, out: str) -> None:
    import torch.distributed as dist

    from prise.eval.rollouts import gather_plans

    dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=2)
    try:
        local = {"t1-v3": (rank + 1, rank)} | ({"t2-v3": (5, 2)} if rank == 0 else {})
        Path(f"{out}.{rank}").write_text(json.dumps(gather_plans(local, 2)))
    finally:
        dist.destroy_process_group()


def test_the_ranks_counts_are_summed_on_every_rank(tmp_path: Path) -> None:
    import torch.multiprocessing as mp

    mp.spawn(_gather_on_rank, args=(str(tmp_path / "store"), str(tmp_path / "out")), nprocs=2)
    for rank in (0, 1):  # rank 0 planned 1 (0 malformed) and rank 1 2 (1) on t1; only rank 0 played t2
        assert json.loads((tmp_path / f"out.{rank}").read_text()) == {"t1-v3": [3, 1], "t2-v3": [5, 2]}
