"""Errors that were there but buried (30-100 lines, a Namespace dump, a double traceback) end in
one ``prise: error:`` line through `prise fit`, naming the option and what was expected, and
nothing is written (docs/RELIABILITY.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from prise.cli.main import main as prise_main
from tests.builders import stage1_checkpoint
from tests.cli.test_bad_inputs import CONFIGS, TASK, _hashes

ROOT = Path(__file__).parents[2]


@pytest.fixture
def prise_fit(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    """`prise fit ARGS` run from ``cwd`` in this process (as `prise` runs it: exit code and the
    stderr lines; a traceback would fail the test). Saves the ~8 s of a process start per case.
    Lines of a wandb session that an earlier test left open in this process are not the command's
    (a user's own process has none) and are left out."""

    def call(*args: str, cwd: Path) -> tuple[int, list[str]]:
        monkeypatch.chdir(cwd)
        monkeypatch.setattr(sys, "argv", ["prise", "fit", *args])
        capsys.readouterr()
        try:
            code = prise_main()
        except SystemExit as exit:  # a parse error: jsonargparse exits
            code = exit.code
        lines = capsys.readouterr().err.strip().splitlines()
        return code, [line for line in lines if not line.startswith("wandb:")]

    return call


def _bc(data: Path, *more: str) -> list[str]:
    return [
        "--config",
        str(CONFIGS / "bc_state.yaml"),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks=[{TASK}]",
        "--data.init_args.task_embedding=onehot",
        "--trainer.max_steps=2",
        *more,
    ]


@pytest.mark.parametrize(
    ("yaml", "expected"),
    [
        (
            "model.init_args.nonsense: 3",
            "model: Option 'nonsense' is not accepted (prise.policies.bc.policy.BCPolicy)",
        ),
        (
            "data.init_args.history: ten",
            "data.history: Expected a <class 'int'>. Got value: ten (prise.data.datamodule.DemoDataModule)",
        ),
    ],
    ids=["unknown_key", "wrong_type"],
)
def test_a_bad_key_or_value_is_one_line(
    yaml: str, expected: str, state_data: Path, tmp_path: Path, prise_fit
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"config: {CONFIGS / 'bc_state.yaml'}\n{yaml}\n")
    code, err = prise_fit("--config", str(bad), f"--data.init_args.data_dir={state_data}", cwd=tmp_path)
    assert code == 2 and len(err) <= 3, err
    assert err[-1] == f"prise: error: {expected}; `prise fit --help` lists the options"
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("option", "expected"),
    [
        ("--data.init_args.batch_size=0", "data.init_args.batch_size=0: expected an integer >= 1"),
        ("--data.init_args.history=0", "data.init_args.history=0: expected an integer >= 1"),
        (
            "--data.init_args.val_fraction=1.0",
            "data.init_args.val_fraction=1.0: expected a fraction in [0, 1)",
        ),
        ("--trainer.max_steps=-5", "trainer.max_steps=-5: expected a step count >= 0 (or -1: no limit)"),
    ],
    ids=["batch_size", "history", "val_fraction", "max_steps"],
)
def test_values_that_cannot_work_are_refused_where_they_enter(
    option: str, expected: str, state_data: Path, tmp_path: Path, prise_fit
) -> None:
    before = _hashes(state_data)
    code, err = prise_fit(*_bc(state_data, option), cwd=tmp_path)
    assert code == 1 and len(err) <= 3 and err[-1].startswith(f"prise: error: {expected}"), err
    assert _hashes(state_data) == before and not (tmp_path / "runs").exists()


def test_a_stage1_of_other_observations_is_one_line(
    stage1_run, pixel_data: Path, tmp_path: Path, prise_fit
) -> None:
    code, err = prise_fit(
        "--config",
        str(CONFIGS / "fewshot_state.yaml"),
        f"--data.init_args.data_dir={pixel_data}",
        f"--data.init_args.tasks=[{TASK}]",
        f"--model.init_args.pretrained={stage1_checkpoint(stage1_run)}",
        "--data.init_args.obs_keys={corner_rgb: corner_rgb, proprio: proprio}",
        cwd=tmp_path,
    )
    assert code == 1 and len(err) <= 3, err
    assert (
        err[-1].startswith("prise: error: the data does not match the stage-I checkpoint")
        and "obs_shapes" in err[-1]
    )


def test_the_generators_out_is_checked(tmp_path: Path, monkeypatch, capsys) -> None:
    from prise.cli.data import main as prise_data
    from prise.data.demo_file_writer import DemoFileWriter

    taken = tmp_path / "notes.txt"
    taken.write_text("the user's file")
    assert prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(taken)]) == 2
    assert f"--out {taken}: is a file; expected a folder" in capsys.readouterr().err
    assert taken.read_text() == "the user's file"

    def read_only(self: DemoFileWriter) -> None:  # what a read-only folder gives a non-root user
        raise PermissionError(13, "Permission denied", str(self.tmp_path))

    monkeypatch.setattr(DemoFileWriter, "__enter__", read_only)
    out = tmp_path / "demos"
    assert prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("prise: error: --out ") and "cannot write (Permission denied)" in err
    assert not list(out.glob("*"))


def _widen(path: Path, demo: str, key: str) -> None:
    import h5py
    import numpy as np

    with h5py.File(path, "a") as f:
        group = f[f"data/{demo}"]
        wide = group[key][()]
        del group[key]
        group.create_dataset(key, data=np.concatenate([wide, wide[:, :3]], axis=1))


@pytest.mark.parametrize(
    ("where", "expected"),
    [
        ("inside", "reach-v3_demo.hdf5 [demo_1/obs/state]: width (42,); expected (39,) like the first demo"),
        (
            "inside_actions",
            "reach-v3_demo.hdf5 [demo_1/actions]: action width 7; expected 4 like the first demo",
        ),
        ("between", "drawer-close-v3_demo.hdf5 [obs/state]: observation 'state' of shape (42,), but"),
    ],
)
def test_widths_that_differ_name_the_file(
    where: str, expected: str, state_data: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    import shutil

    from tests.cli.test_bad_inputs import _prise

    data = tmp_path / "data"
    data.mkdir()
    for task in ("reach-v3", "drawer-close-v3"):
        shutil.copy(state_data / f"{task}_demo.hdf5", data)
    if where == "inside":
        _widen(data / "reach-v3_demo.hdf5", "demo_1", "obs/state")
    elif where == "inside_actions":
        _widen(data / "reach-v3_demo.hdf5", "demo_1", "actions")
    else:
        for demo in ("demo_0", "demo_1", "demo_2"):
            _widen(data / "drawer-close-v3_demo.hdf5", demo, "obs/state")
    before = _hashes(data)
    code, last = _prise(
        ["fit", *_bc(data), "--data.init_args.tasks=[reach-v3,drawer-close-v3]"],
        monkeypatch,
        capsys,
    )
    assert code == 1 and last.startswith("prise: error: ") and expected in last, last
    assert _hashes(data) == before


def test_every_tool_ends_an_error_the_same_way(tmp_path: Path, capsys) -> None:
    from prise.cli import data, diagnose, report, study, tokenize
    from prise.cli import eval as evaluate

    missing = str(tmp_path / "nope.ckpt")
    (tmp_path / "a_file").write_text("x")
    calls = {
        "prise eval": lambda: evaluate.main(["--ckpt_path", missing]),
        "prise tokenize": lambda: tokenize.main(["--ckpt_path", missing, "--vocab_size", "20"]),
        "prise diagnose": lambda: diagnose.main(["--ckpt_path", missing]),
        "prise-report": lambda: report.main([str(tmp_path / "no_runs")]),
        "prise-study": lambda: study.main(["quickstart", "--values", "3"], tmp_path),
        "prise-data": lambda: data.main(["metaworld", "--tasks", TASK, "--out", str(tmp_path / "a_file")]),
    }
    for tool, call in calls.items():
        code = call()
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert code in (1, 2) and last.startswith("prise: error: "), (tool, last)


def test_a_step_limit_past_metaworlds_is_refused_before_training(
    state_data: Path, tmp_path: Path, prise_fit
) -> None:
    # it used to fail in the first evaluation, after training, with a traceback
    code, err = prise_fit(*_bc(state_data, "--trainer.callbacks.init_args.max_steps=600"), cwd=tmp_path)
    assert code == 1 and not any("Traceback" in line for line in err), err
    assert err[-1].startswith("prise: error: RolloutEvaluation max_steps=600 exceeds MetaWorld's path length")
    assert not list(tmp_path.rglob("*.ckpt"))


def test_cached_latents_of_augmented_images_are_refused_through_the_cli(
    pixel_data: Path, tmp_path: Path, prise_fit
) -> None:
    import lightning.pytorch as pl
    from lightning.pytorch.loggers import CSVLogger

    from prise.actions.prise.network import NetworkSpec
    from prise.actions.prise.pretraining import PrisePretraining
    from prise.data.datamodule import DemoDataModule
    from prise.training.callbacks.skill_tokenization import SkillTokenization
    from tests.builders import quiet_trainer

    pixels = {"corner_rgb": "corner_rgb", "proprio": "proprio"}
    dm = DemoDataModule(pixel_data, [TASK], obs_keys=pixels, batch_size=4, task_embedding="none")
    dm.setup("fit")
    spec = NetworkSpec(
        encoders={"corner_rgb": "drq", "proprio": "linear"}, latent_dim=32, depth=1, heads=2, code_dim=8
    )
    trainer = quiet_trainer(
        tmp_path,
        max_steps=1,
        logger=CSVLogger(tmp_path, name="stage1"),
        callbacks=[SkillTokenization(vocab_size=12, min_frequency=1)],
    )
    pl.seed_everything(0)
    trainer.fit(PrisePretraining(spec, data_spec=dm.data_spec), datamodule=dm)
    stage1 = stage1_checkpoint((trainer, None))
    code, err = prise_fit(
        "--config",
        str(CONFIGS / "fewshot_state.yaml"),
        f"--data.init_args.data_dir={pixel_data}",
        f"--data.init_args.tasks=[{TASK}]",
        "--data.init_args.obs_keys={corner_rgb: corner_rgb, proprio: proprio}",
        "--data.init_args.task_embedding=none",
        "--data.init_args.shift_pad=4",
        f"--model.init_args.pretrained={stage1}",
        "--model.init_args.cache_latents=true",
        "--trainer.max_steps=2",
        cwd=tmp_path,
    )
    assert code == 1 and len(err) <= 4, err  # Lightning's three start lines, then ours
    assert err[-1].startswith("prise: error: model.init_args.cache_latents=true needs unaugmented inputs")
    assert not list((tmp_path / "runs").rglob("*.ckpt"))


def test_a_usage_error_is_one_line_in_every_tool(tmp_path: Path, capsys) -> None:
    from prise.cli import data, diagnose, report, study, tokenize
    from prise.cli import eval as evaluate

    calls = {  # argparse used to print the whole usage, then `<prog>: error:`
        "prise eval": (evaluate.main, ["--ckpt_path", "x.ckpt", "--episodes", "ten"], "--episodes"),
        "prise tokenize": (tokenize.main, ["--ckpt_path", "x.ckpt"], "--vocab_size"),
        "prise diagnose": (diagnose.main, ["--episodes", "1"], "--ckpt_path"),
        "prise-report": (report.main, ["--reps", "many", "runs"], "--reps"),
        "prise-study": (lambda a: study.main(a, tmp_path), ["huge"], "'huge'"),
        "prise-data metaworld": (data.main, ["metaworld", "--demos", "some"], "--demos"),
    }
    for tool, (main, argv, culprit) in calls.items():
        with pytest.raises(SystemExit) as exit:
            main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert exit.value.code == 2 and len(err) == 1, (tool, err)
        assert err[0].startswith("prise: error: ") and culprit in err[0], (tool, err)
        assert err[0].endswith(f"(`{tool} --help` lists the options)"), (tool, err)


def test_a_truncated_checkpoint_given_to_fit_is_one_line(state_data: Path, tmp_path: Path, prise_fit) -> None:
    run = tmp_path / "elsewhere"
    run.mkdir()
    (run / "good.ckpt").write_bytes(b"kept as it is")
    truncated = run / "epoch=3.ckpt"
    truncated.write_bytes(b"PK\x03\x04" + b"\x00" * 100)  # a zip header, then nothing
    before = _hashes(run)
    code, err = prise_fit(*_bc(state_data, f"--ckpt_path={truncated}"), cwd=tmp_path)
    assert code == 1 and len(err) <= 3, err  # it was a 20-line OSError from Lightning's parser
    assert err[-1].startswith(f"prise: error: {truncated}: not a readable checkpoint")
    assert err[-1].endswith("checkpoints beside it: good.ckpt (pass one as --ckpt_path)")
    assert _hashes(run) == before


def test_a_study_checks_its_configs_and_data_folder_before_snakemake(tmp_path: Path, capsys) -> None:
    from prise.cli import study

    # from a folder without configs/ (it used to fail inside Snakemake, a traceback per job)
    assert study.main(["quickstart", "--dry_run"], tmp_path) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith(f"prise: error: {tmp_path}/configs/") and "from the repository's root" in last
    (tmp_path / "demos").write_text("a file")
    argv = ["quickstart", "--data_dir", str(tmp_path / "demos"), "--root", str(tmp_path / "s"), "--dry_run"]
    assert study.main(argv, ROOT) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert (
        last
        == f"prise: error: --data_dir {tmp_path / 'demos'}: is a file; expected a folder for the demo files"
    )
    # a choice is made on pretraining data: a held-out task is refused through the CLI too
    argv = [
        "cpu",
        "--choose",
        "act_chunk",
        "--tasks",
        "assembly-v3",
        "--root",
        str(tmp_path / "c"),
        "--dry_run",
    ]
    assert study.main(argv, ROOT) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == "prise: error: the act_chunk choice would train on held-out tasks ['assembly-v3']"
    assert not (tmp_path / "s").exists() and not (tmp_path / "c").exists()


def test_bf16_on_the_cpu_is_said_with_what_to_use(state_data: Path, tmp_path: Path, prise_fit) -> None:
    quick = ("--trainer.fast_dev_run=true", "--trainer.callbacks.init_args.episodes_per_task=1")
    code, err = prise_fit(*_bc(state_data, "--trainer.precision=bf16-mixed", *quick), cwd=tmp_path)
    assert code == 0
    said = [
        line for line in err if line.startswith("prise: warning: trainer.precision=bf16-mixed on the CPU")
    ]
    assert len(said) == 1 and "--trainer.precision=32-true" in said[0]
    code, err = prise_fit(*_bc(state_data, *quick), cwd=tmp_path)  # the CPU configs' 32-true: no word
    assert code == 0 and not any("trainer.precision=" in line for line in err)
