"""`prise-study --ablation`: which stage-I runs each value reuses or retrains, what stage II and the
few-shot runs get, read off the plan's jobs (the jobs themselves run as in the main study)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from prise.cli.study import build_parser, main, plan_of
from prise.core.suites import HELDOUT5
from prise.experiments.plan import Plan
from prise.experiments.plan_builder import PlanBuilder
from prise.experiments.scales import SCALES
from prise.study.job import fit_args, stage1_checkpoint

ROOT = Path(__file__).parents[2]


@pytest.fixture()
def plan(tmp_path: Path):
    """An ablation's plan as ``(kind, its base folder, run name, arguments)`` per job, in order;
    ``study`` is the main study's folder, a stage-I path in a run's arguments is resolved."""
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path / "study"))

    def jobs(name: str, values: list[str]) -> list[tuple[str, str, str, tuple[str, ...]]]:
        built = Plan(
            tmp_path / "study", ROOT, PlanBuilder(scale, [0, 1], ["hand-insert-v3"]).ablation(name, values)
        )
        out = []
        for job in built.jobs:
            parts = job.id.split("/")
            base = parts[1] if parts[0] == "ablations" else "study"
            if job.kind == "fit":
                out.append((parts[-2], base, parts[-1], tuple(fit_args(built, job))))
            elif job.kind == "tokenize":
                out.append(("tokenize", str(stage1_checkpoint(built, job.stage1_of)), job.args[0], ()))
        return out

    return jobs


def test_a_stage_one_setting_retrains_stage_one_per_value_and_seed(plan) -> None:
    calls = plan("num_codes", ["10", "20"])
    pretrains = [c for c in calls if c[0] == "pretrain"]
    own = [c for c in pretrains if "--model.init_args.network.num_codes=20" in c[3]]
    assert [c[2] for c in own] == ["pretrain-metaworld-mt45-s0", "pretrain-metaworld-mt45-s1"]
    assert {c[1] for c in own} == {"num_codes-20"}  # beside the main study, not over it
    assert {c[1] for c in pretrains if c not in own} == {"study"}  # the default value reuses the main runs
    fewshot = [c for c in calls if c[0] == "fewshot"]
    assert len(fewshot) == 4 and all(c[2].startswith("prise-metaworld-hand-insert-s") for c in fewshot)
    assert any("num_codes-20/pretrain" in o for c in fewshot if c[1] == "num_codes-20" for o in c[3])


def test_a_vocabulary_size_reuses_stage_one_and_reruns_stage_two(plan) -> None:
    calls = plan("vocab_size", ["100", "200"])
    assert {c[1] for c in calls if c[0] == "pretrain"} == {"study"}  # no stage-I retraining
    tokenized = [c for c in calls if c[0] == "tokenize"]
    assert [c[2] for c in tokenized] == ["100", "100"]  # per seed, only for the non-default size
    fewshot = [c for c in calls if c[0] == "fewshot" and c[1] == "vocab_size-100"]
    assert all(any(o.endswith("vocab100.ckpt") for o in c[3]) for c in fewshot) and len(fewshot) == 2


def test_k_reaches_both_stages(plan) -> None:
    calls = plan("horizon", ["5"])
    assert all("--data.init_args.future=5" in c[3] for c in calls if c[0] == "pretrain")
    assert all(
        {"--data.init_args.future=5", "--model.init_args.horizon=5"} <= set(c[3])
        for c in calls
        if c[0] == "fewshot"
    )


def test_bad_ablation_values_are_named(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cpu", "--ablation", "num_codes", "--values", "ten"]) == 1
    assert "'ten' is not a valid num_codes" in capsys.readouterr().err
    assert main(["cpu", "--values", "10"]) == 1
    assert "--values needs --ablation" in capsys.readouterr().err


def test_acts_chunk_size_is_a_sweep_of_act(plan) -> None:
    calls = plan("act_chunk", ["5"])
    fewshot = [c for c in calls if c[0] == "fewshot"]
    assert {c[2].split("-")[0] for c in fewshot} == {"act"}  # the ACT runs, not PRISE's
    assert all({"--model.init_args.chunk_size=5", "--data.init_args.future=4"} <= set(c[3]) for c in fewshot)


def test_the_chosen_k_is_the_cpu_configs_and_its_main_runs(plan) -> None:
    import yaml

    config = yaml.safe_load((ROOT / "configs/metaworld/act_state.yaml").read_text())
    k = str(config["model"]["init_args"]["chunk_size"])  # chosen by --choose act_chunk
    assert (
        config["model"]["init_args"]["chunk_size"] == int(k) and config["data.init_args.future"] == int(k) - 1
    )
    calls = plan("act_chunk", [k, "10"])
    fewshot = [c for c in calls if c[0] == "fewshot"]
    main_runs = [c for c in fewshot if c[1] == "study"]  # k's row: the main runs, on the config's k
    assert len(main_runs) == 2 and not any("chunk_size" in a for c in main_runs for a in c[3])
    assert {c[1] for c in fewshot if "--model.init_args.chunk_size=10" in c[3]} == {"act_chunk-10"}


def test_the_ablation_table_has_intervals_and_zeta(tmp_path: Path) -> None:
    from prise.report.ablation_table import ablation_table
    from tests.report.test_report import _results

    rows: dict[str, list[Path]] = {}
    for value, rate in (("on", 0.6), ("off", 0.2)):
        rows[value] = []
        for seed in (0, 1):
            for task in ("a-v3", "b-v3"):
                folder = tmp_path / value / f"{task}-s{seed}"
                _results(folder, "prise", seed, [{task: rate + 0.1 * seed}, {task: rate}])
                rows[value].append(folder)
    text = ablation_table(
        "dynamics", "with or without loss_dyn", rows, zetas={"on": [0.5, 0.7], "off": [0.01]}, reps=500
    )
    lines = text.splitlines()
    assert (
        lines[2] == "| dynamics | mean success % (best / final) | IQM best [95% CI] | IQM final [95% CI] "
        "| zeta (stage I) | seeds | runs |"
    )
    on = lines[4].split(" | ")
    assert on[0] == "| on" and on[1] == "65.0 ± 5.0 / 60.0 ± 0.0" and on[2].startswith("65.0 [60.0, 70.0]")
    assert on[4:] == ["0.600", "2", "4 |"]  # zeta: the mean over the value's seeds
    assert lines[5].split(" | ")[4] == "0.010"
    assert lines[7:10] == [
        "| dynamics | a | b |",
        "|---|---|---|",
        "| on | 65.0 ± 5.0 / 60.0 ± 0.0 | 65.0 ± 5.0 / 60.0 ± 0.0 |",
    ]
    assert lines[10] == "| off | 25.0 ± 5.0 / 20.0 ± 0.0 | 25.0 ± 5.0 / 20.0 ± 0.0 |"


def test_a_frozen_bc_encoder_is_bc_pretrained_with_freeze_encoder(plan) -> None:
    calls = plan("bc_encoder", ["frozen", "finetuned"])
    fewshot = [c for c in calls if c[0] == "fewshot"]
    assert all(c[2].startswith("bc_pretrained") for c in fewshot) and len(fewshot) == 4
    frozen = [c for c in fewshot if c[1] == "bc_encoder-frozen"]
    # its runs are named as `prise fit` names a frozen-encoder BCPolicy's
    assert all(c[2].startswith("bc_pretrained_frozen-metaworld-hand-insert-s") for c in frozen)
    assert len(frozen) == 2 and all("--model.init_args.freeze_encoder=true" in c[3] for c in frozen)
    assert {c[1] for c in fewshot if c not in frozen} == {"study"}  # fine-tuned: the table's own runs
    assert {c[1] for c in calls if c[0] == "pretrain"} == {"study"}


def test_a_bad_bc_encoder_value_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["cpu", "--ablation", "bc_encoder", "--values", "thawed"]) == 1
    assert "'thawed' is not a valid bc_encoder" in capsys.readouterr().err


def test_several_ablations_are_one_plan(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    args = build_parser().parse_args(
        ["cpu", "--ablation", "vocab_size", "horizon", "--seeds", "0", "1", "--root", str(tmp_path)]
    )
    jobs = plan_of(args, ROOT).jobs
    assert [j.id for j in jobs if j.kind == "table"] == [
        "tables/ablation-vocab_size",
        "tables/ablation-horizon",
    ]
    main_runs = [j.id for j in jobs if j.id.startswith("fewshot/")]
    assert len(main_runs) == len(set(main_runs)) == 10  # the default values' runs, once for both
    assert main(["cpu", "--ablation", "vocab_size", "horizon", "--values", "100"]) == 1
    assert "--values belongs to one ablation; --ablation names 2" in capsys.readouterr().err


def test_the_plan_holds_the_main_runs_an_ablation_needs(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path))
    builder = PlanBuilder(scale, [0, 1], ["hand-insert-v3"])
    jobs = [(j.kind, j.id) for j in builder.ablation("vocab_size", ["100", "200"]) if j.kind != "demos"]
    assert jobs == [
        ("fit", "pretrain/pretrain-metaworld-mt45-s0"),  # the main stage I, once per seed
        ("tokenize", "ablations/vocab_size-100/stage1-s0-vocab100"),
        ("fit", "ablations/vocab_size-100/fewshot/prise-metaworld-hand-insert-s0"),
        ("fit", "pretrain/pretrain-metaworld-mt45-s1"),
        ("tokenize", "ablations/vocab_size-100/stage1-s1-vocab100"),
        ("fit", "ablations/vocab_size-100/fewshot/prise-metaworld-hand-insert-s1"),
        ("fit", "fewshot/prise-metaworld-hand-insert-s0"),  # the default value: the main study's runs
        ("fit", "fewshot/prise-metaworld-hand-insert-s1"),
        ("table", "tables/ablation-vocab_size"),
    ]
    own = [j.id for j in builder.ablation("num_codes", ["20"]) if j.kind == "fit"]  # its own stage I only
    assert own[0] == "ablations/num_codes-20/pretrain/pretrain-metaworld-mt45-s0" and len(own) == 4


@pytest.mark.parametrize(
    ("name", "value", "method", "wanted"),
    [
        ("token_set", "vocabulary", "prise", "--model.init_args.token_set=vocabulary"),
        ("act_encoder", "finetuned", "act_pretrained_finetuned", "--model.init_args.freeze_encoder=false"),
        ("demo_draw", "first", "prise", "--data.init_args.demo_seed=null"),
    ],
)
def test_a_fidelity_fix_runs_its_earlier_choice_beside_the_main_runs(
    tmp_path: Path, name: str, value: str, method: str, wanted: str
) -> None:
    """The second fidelity pass's before / after: the earlier choice gets its own runs, the new
    default's row is the main study's runs (nothing trained twice)."""
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path))
    jobs = PlanBuilder(scale, [0], cwd=ROOT).ablation(name)
    runs = [j for j in jobs if j.kind == "fit" and not j.pretraining]
    earlier = [j for j in runs if j.id.startswith(f"ablations/{name}-{value}/")]
    main = [j for j in runs if j.id.startswith("fewshot/")]
    assert len(earlier) == len(main) == len(HELDOUT5)
    assert all(wanted in j.args for j in earlier) and not any(wanted in j.args for j in main)
    assert {j.id.split("/")[-1].split("-metaworld")[0] for j in earlier} == {method}
    # the demo draw comes after the seed's own (--data.init_args.demo_seed=0), so it wins
    if name == "demo_draw":
        assert all(j.args.index(wanted) > j.args.index("--data.init_args.demo_seed=0") for j in earlier)


def test_the_loss_form_ablation_pretrains_its_own_stage_one(tmp_path: Path) -> None:
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path))
    jobs = PlanBuilder(scale, [0], cwd=ROOT).ablation("loss_form", ["mean"])
    (stage,) = [j for j in jobs if j.pretraining]
    assert stage.id.startswith("ablations/loss_form-mean/")
    assert "--model.init_args.loss_form=mean" in stage.args


def test_an_ablation_values_mean_holds_only_its_seeds_with_every_task(tmp_path: Path) -> None:
    from prise.report.ablation_table import ablation_table
    from tests.report.test_report import _results

    folders = []
    for seed, task, rate in ((0, "a-v3", 0.2), (0, "b-v3", 0.4), (1, "a-v3", 0.9)):  # seed 1: b still to run
        folders.append(tmp_path / f"{task}-s{seed}")
        _results(folders[-1], "prise", seed, [{task: rate}])
    on = ablation_table("dynamics", "with or without loss_dyn", {"on": folders}, reps=200).splitlines()[4]
    assert on.split(" | ")[1] == "30.0 / 30.0" and on.endswith("| 1 of 2 | 3 |")  # seed 0's mean only


def test_an_ablations_title_ends_in_one_stop(tmp_path: Path) -> None:
    from prise.report.ablation_table import ablation_table
    from tests.report.test_report import _results

    _results(tmp_path / "a-v3-s0", "prise", 0, [{"a-v3": 0.5}])
    for about, title in (
        ("with or without loss_dyn", "with or without loss_dyn."),
        ("frozen or not?", "frozen or not?"),
    ):
        text = ablation_table("dynamics", about, {"on": [tmp_path / "a-v3-s0"]}, reps=20)
        assert text.splitlines()[0] == f"Ablation `dynamics`: {title}"


def test_each_value_is_paired_with_the_default_by_seed_even_under_another_method_name(tmp_path: Path) -> None:
    from prise.report.ablation_table import ablation_table
    from tests.report.test_report import _results

    rows: dict[str, list[Path]] = {}
    # the fix (frozen) and the earlier choice (finetuned, its runs renamed), each seed's luck shared
    for value, method, shift in (
        ("frozen", "act_pretrained", 0.0),
        ("finetuned", "act_pretrained_finetuned", -0.2),
    ):
        rows[value] = []
        for seed in (0, 1, 2):
            for task, base in (("a-v3", 0.5), ("b-v3", 0.7)):
                rate = base + 0.1 * seed + shift
                folder = tmp_path / value / f"{task}-s{seed}"
                _results(folder, method, seed, [{task: rate - 0.1}, {task: rate}])
                rows[value].append(folder)
    text = ablation_table(
        "act_encoder", "frozen or fine-tuned", rows, "act_pretrained", reps=300, default="frozen"
    )
    # every paired cell differs by -0.2: the seeds' luck cancels, so the interval is a point
    assert "| finetuned - frozen | -20.0 [-20.0, -20.0] | -20.0 [-20.0, -20.0] | 3 | 2 |" in text
    assert "- finetuned against frozen (3 shared seeds): lower under best and final." in text
    assert "paired by seed" not in ablation_table("act_encoder", "x", rows, "act_pretrained", reps=300)


@pytest.mark.parametrize(
    "name", ["bc_encoder", "act_encoder", "act_chunk", "token_set", "horizon", "demo_draw"]
)
def test_the_default_values_row_is_the_main_studys_runs_as_they_ran(tmp_path: Path, name: str) -> None:
    # bc_encoder's default, "finetuned", names freeze_encoder=false, a class default BC's config
    # leaves unset: naming it in the main runs changed their settings, and a study reran all ten
    scale = dataclasses.replace(SCALES["cpu"], root=str(tmp_path))
    builder = PlanBuilder(scale, [0, 1], ["hand-insert-v3"])
    main_runs = {j.id: j for j in builder.study() if j.kind == "fit"}
    default = [j for j in builder.ablation(name) if j.id.startswith("fewshot/")]
    assert len(default) == 2
    for job in default:
        assert job.args == main_runs[job.id].args
