"""Checkpoints stand alone: a few-shot policy trained through `prise fit` evaluates the same after
its stage-I checkpoint is deleted, through `prise validate`, `load_from_checkpoint` and `prise eval`;
and `--trainer.default_root_dir` puts the whole run folder where it says."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from prise.cli.eval import main as eval_main
from prise.cli.fit import cli_main
from prise.core.file_hash import file_hash
from prise.core.phase_clock import RUN_CLOCK
from prise.eval.results import ResultsFile
from prise.policies.bc.policy import BCPolicy
from prise.policies.loading import load_policy
from prise.policies.prise.skill_policy import SkillPolicy
from tests.builders import QUICK_ROLLOUTS, end_rollouts, quiet_trainer, stage1_checkpoint, state_datamodule

ROOT = Path(__file__).parents[2]
# evaluated only at the end of fit: after last.ckpt was saved, so only results.json holds it
ROLLOUTS = end_rollouts(max_steps=30)


def _args(data: Path, stage1: Path, root: Path) -> list[str]:
    return [
        "--config",
        str(ROOT / "configs" / "metaworld" / "fewshot_state.yaml"),
        f"--trainer.default_root_dir={root}",
        "--trainer.max_epochs=2",
        "--trainer.logger.init_args.project=t",
        f"--trainer.callbacks=[{json.dumps(ROLLOUTS)}]",
        f"--data.init_args.data_dir={data}",
        "--data.init_args.tasks=[reach-v3]",
        "--data.init_args.history=4",
        f"--model.init_args.pretrained={stage1}",
        "--model.init_args.lr=0.001",
        "--data.init_args.task_embedding=minilm",
        "--checkpoint.every_n_train_steps=0",  # as stage1_run; per epoch
    ]


def test_fewshot_checkpoint_evaluates_without_its_stage1_file(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")  # not "disabled": wandb keeps the first mode it saw
    monkeypatch.chdir(tmp_path)
    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    root = tmp_path / "my_runs"
    RUN_CLOCK.count("env_steps", 115)  # an earlier evaluation in this process is not this run's
    cli_main(["fit", *_args(pretrain_data, stage1, root)])

    # --trainer.default_root_dir: the whole run folder is DIR/<run name>, nothing in ./runs
    run = root / "prise-metaworld-reach-s0"
    assert {"metrics.csv", "config.yaml", "checkpoints", "eval"} <= {p.name for p in run.iterdir()}
    assert not (tmp_path / "runs").exists()
    fitted = ResultsFile.read(run / "eval" / "results.json")
    assert fitted.finished and len(fitted.training_evaluations()) == 1
    final = fitted.final().tasks["reach-v3"]
    tested = fitted.test("final").tasks["reach-v3"]  # the final checkpoint on the test episodes
    # timing.json: the run's wall time by phase; what it counted agrees with what the run did
    (timing,) = json.loads((run / "timing.json").read_text())["segments"]
    phases = timing["phases"]
    assert {"fit start", "data/relabel", "training steps", "checkpoints", "teardown"} <= set(phases)
    assert {"eval/env construction", "eval/simulation", "eval/policy", "eval/other"} <= set(phases)
    assert timing["wall"] == pytest.approx(sum(phases.values()), abs=0.01)
    assert timing["counts"]["env_steps"] == round(
        final.mean_length * final.episodes + tested.mean_length * tested.episodes
    )
    assert timing["counts"]["evaluations"] == 1
    assert timing["threads"] == torch.get_num_threads()  # the count that decides its float rounding
    assert (
        timing["counts"]["train_steps"]
        == json.loads((run / "eval" / "results.json").read_text())["evaluations"][0]["step"]
    )

    stage1.unlink()  # from here on, only the few-shot checkpoint exists
    ckpt = run / "checkpoints" / "last.ckpt"
    metrics = (run / "metrics.csv").read_bytes()
    cli_main(["validate", *_args(pretrain_data, stage1, root), f"--ckpt_path={ckpt}"])
    validated = ResultsFile.read(run / "eval" / "results.json")
    # the fit's evaluation is kept, the validate's is added beside it; the fit's metrics untouched
    assert [e.source for e in validated.evaluations] == ["fit", "test_selected", "test_final", "validate"]
    assert validated.evaluations[3].tasks["reach-v3"] == final and validated.final() == fitted.final()
    assert (run / "metrics.csv").read_bytes() == metrics
    assert "eval/mean_success" in (run / "metrics_validate.csv").read_text().splitlines()[0]

    policy = SkillPolicy.load_from_checkpoint(ckpt, map_location="cpu")
    assert policy.eval_tasks[0].name == "reach-v3" and len(policy.tokenizer) > 10
    assert policy.hparams.stage1["vocabulary"] is not None

    argv = ["--ckpt_path", str(ckpt), *QUICK_ROLLOUTS, "--max_steps", "30", "--seed", "1000"]
    capsys.readouterr()
    assert eval_main(argv) == 0  # the validation episodes' seed: the fit's own final evaluation again
    (written,) = (run / "eval").glob("eval-step*-2ep-seed1000.json")
    record = ResultsFile.read(written)
    evaluated = record.final()
    assert record.provenance["checkpoint"] == file_hash(ckpt) and record.provenance["data"] == {}
    assert record.provenance["evaluation"]["seed"] == 1000 and record.provenance["code"]["commit"]
    assert evaluated.tasks["reach-v3"] == final
    said = capsys.readouterr().out  # what runs, then one line: step, mean success, seconds
    step = f"eval step {evaluated.step}"
    assert f"{step}: rolling out 1 task(s) x 2 episode(s) ..." in said
    assert f"{step}: mean success {100 * evaluated.mean_success:.1f}% over 1 task(s), " in said


def test_bc_pretrained_checkpoint_stands_alone(stage1_run, pretrain_data: Path, tmp_path: Path) -> None:
    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    dm = state_datamodule(pretrain_data, setup=False, batch_size=64, max_demos_per_task=2)
    bc = BCPolicy(pretrained=str(stage1), data_spec=dm.data_spec)
    fit = quiet_trainer(tmp_path, max_steps=2, enable_checkpointing=False)
    fit.fit(bc, datamodule=dm)
    bc_ckpt = tmp_path / "bc.ckpt"
    fit.save_checkpoint(bc_ckpt)
    stage1.unlink()
    loaded, _ = load_policy(bc_ckpt)
    assert isinstance(loaded, BCPolicy) and loaded.method_name == "bc_pretrained"
    assert [t.name for t in loaded.eval_tasks] == ["reach-v3"] and loaded.eval_tasks[0].env_args[
        "type"
    ] == "metaworld"
    obs, emb = {"state": torch.randn(2, 4, 39)}, torch.randn(2, 384)  # two state windows, T = 4

    def act(m: BCPolicy) -> torch.Tensor:
        return m.eval().act_from_latent(m.latent_from_tokens(m.step_tokens(obs, emb)))

    assert torch.equal(act(loaded), act(bc))

    # A checkpoint of the earlier package layout (prise.lit.*), as LightningCLI wrote it, still loads.
    checkpoint = torch.load(bc_ckpt, weights_only=True)
    checkpoint["prise_module"] = "prise.lit.bc_policy.BCPolicy"
    checkpoint["hyper_parameters"] |= {
        "_class_path": "prise.lit.bc_policy.BCPolicy",
        "_instantiator": "lightning.pytorch.cli.instantiate_module",
    }
    torch.save(checkpoint, old := tmp_path / "bc-old-layout.ckpt")
    loaded_old, _ = load_policy(old)
    assert isinstance(loaded_old, BCPolicy) and torch.equal(act(loaded_old), act(bc))


def test_a_replaced_stage1_file_is_never_read_back(stage1_run, tmp_path: Path) -> None:
    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    policy = SkillPolicy(str(stage1), mode="fewshot")
    stage1.write_bytes(b"not a checkpoint any more")
    rebuilt = SkillPolicy(**dict(policy.hparams))  # as load_from_checkpoint does
    assert rebuilt.tokenizer.tokens == policy.tokenizer.tokens
    with pytest.raises(ValueError, match="stage1.ckpt: not a readable checkpoint"):
        SkillPolicy(str(stage1))


def test_prise_eval_names_a_bad_checkpoint(tmp_path: Path, capsys) -> None:
    assert eval_main(["--ckpt_path", str(tmp_path / "missing.ckpt")]) == 1
    assert "missing.ckpt: no such checkpoint" in capsys.readouterr().err
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"\x00not a checkpoint")
    assert eval_main(["--ckpt_path", str(junk)]) == 1
    assert "junk.ckpt: not a readable checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("representation", ["fast", "fsq"])
def test_a_chunk_token_checkpoint_stands_alone(
    representation: str, stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A representation's checkpoint holds its fit: it loads with the stage-I file gone and never
    reads the pretraining demos again (a refit would, and could give other tokens)."""
    from prise.policies.chunk_tokens import policy as chunk_policy

    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    options = {"fast": {"vocab_size": 256}, "fsq": {"num_tokens": 2, "fit_steps": 20}}[representation]
    dm = state_datamodule(pretrain_data, setup=False, batch_size=64, max_demos_per_task=2)
    trained = chunk_policy.ChunkTokenPolicy(
        str(stage1), representation=representation, horizon=4, representation_options=options,
        width=32, depth=1, heads=2, fit_cache=False, data_spec=dm.data_spec,
    )  # fmt: skip
    fit = quiet_trainer(tmp_path, max_steps=2, enable_checkpointing=False)
    fit.fit(trained, datamodule=dm)
    ckpt = tmp_path / "chunk.ckpt"
    fit.save_checkpoint(ckpt)
    stage1.unlink()

    def no_demos(record: object) -> None:
        raise AssertionError("a loaded checkpoint read the pretraining demos")

    monkeypatch.setattr(chunk_policy, "pretraining_episodes", no_demos)
    loaded, _ = load_policy(ckpt)
    assert isinstance(loaded, chunk_policy.ChunkTokenPolicy) and loaded.method_name == representation
    chunks = chunk_policy.episode_chunks(np.linspace(-1, 1, 40).reshape(10, 4), 4)
    assert loaded.actions.encode(chunks) == trained.actions.encode(chunks)
    z = torch.randn(3, trained.encoder.latent_dim)
    assert torch.equal(loaded.eval().plan_chunks(z)[0], trained.eval().plan_chunks(z)[0])
