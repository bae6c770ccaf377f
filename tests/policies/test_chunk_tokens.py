"""`ChunkTokenPolicy` over FAST and bins: fitted on the stage-I checkpoint's pretraining demos,
trained through `prise`'s harness with rollouts, played open loop (or re-planned), and rebuilt
from its own checkpoint without refitting."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from prise.policies.chunk_tokens.policy import ChunkTokenPolicy, batch_chunks, episode_chunks
from prise.policies.pretraining_demos import pretraining_episodes
from tests.builders import (
    FEWSHOT_TASK,
    chunk_token_policy,
    end_rollouts,
    fit_with_rollouts,
    stage1_checkpoint,
    state_datamodule,
)

H = 4  # the tests' windows hold a_t .. a_{t+3}


def test_chunks_past_the_end_hold_the_last_action() -> None:
    actions = np.arange(10, dtype=float).reshape(5, 2)
    chunks = episode_chunks(actions, 3, stride=2)
    assert chunks.shape == (3, 3, 2)
    np.testing.assert_array_equal(chunks[2], [[8, 9], [8, 9], [8, 9]])
    valid = torch.tensor([[True, True, False], [True, True, True]])
    batch = torch.as_tensor(episode_chunks(actions, 3)[[3, 1]])
    batch[0, 2] = -1.0  # past the end in the batch: replaced by the last valid action
    np.testing.assert_array_equal(batch_chunks(batch, valid), episode_chunks(actions, 3)[[3, 1]])


@pytest.mark.parametrize("representation", ["fast", "bins", "fsq", "rvq"])
def test_a_chunk_token_policy_trains_rolls_out_and_reloads(
    stage1_run, pretrain_data: Path, tmp_path: Path, representation: str
) -> None:
    options = {
        "fast": {"vocab_size": 256},
        "bins": {"bins": 32},
        "fsq": {"num_tokens": 2, "fit_steps": 30},
        "rvq": {"fit_steps": 30},
    }[representation]
    spec = state_datamodule(pretrain_data).data_spec
    policy = chunk_token_policy(stage1_run, representation, H, options, lr=1e-3, data_spec=spec)
    assert policy.actions.fitted and all(not p.requires_grad for p in policy.encoder.parameters())
    fitted = {k: v.clone() for k, v in policy.actions.state_dict().items()}
    trainer = fit_with_rollouts(policy, pretrain_data, tmp_path)
    # a learned representation fine-tunes the part its paper adapts (FSQ's decoder, RVQ's offset
    # head) by loss_ft_decoder on the task's demos; the rest stays as fitted on the pretraining demos
    tuned = {"fsq": "decoder.", "rvq": "offset."}.get(representation)
    changed = {k for k, v in policy.actions.state_dict().items() if not torch.equal(v, fitted[k])}
    assert (changed and {k.split(".")[0] + "." for k in changed} == {tuned}) if tuned else not changed
    results = json.loads((Path(trainer.log_dir) / "eval" / "results.json").read_text())
    task = results["evaluations"][0]["tasks"][FEWSHOT_TASK]
    assert results["method"] == representation and task["episodes"] == 1 and 1 <= task["mean_length"] <= 40
    # its rollout counted its plans, one per H steps played, and those it could not decode whole
    assert task["plans"] == math.ceil(task["mean_length"] / H)
    assert 0 <= task["malformed_plans"] <= task["plans"]
    # compression and reconstruction on the few-shot demos, which the representation was not fitted on
    measured = results["representation"]
    assert measured["steps"] > 0 and measured["chunks"] >= measured["steps"] / H
    per_chunk = {"fast": None, "bins": H * 4, "fsq": 2, "rvq": 2}[representation]
    if per_chunk:  # a fixed number of tokens per chunk
        assert measured["tokens_per_step"] == pytest.approx(
            per_chunk * measured["chunks"] / measured["steps"]
        )
    if tuned:  # its training length was chosen on every 10th pretraining demo (24 here: 3 held out)
        fit = measured["fit"]
        episodes = list(pretraining_episodes(policy.hparams["stage1"]))
        held_out = sum(len(range(0, len(episodes[i]["actions"]), 2)) for i in (0, 10, 20))  # fit_stride 2
        assert fit["validation_chunks"] == held_out and fit["steps_trained"] == 30 == fit["curve"][-1][0]
    else:
        assert "fit" not in measured
    if representation == "bins":  # a bin's centre is at most half a bin from what it codes
        width = float(np.max(policy.actions.high - policy.actions.low)) / 32
        assert measured["reconstruction_l1"] < width and measured["malformed_chunks"] == 0
    # the chunk plays open loop: one plan per H steps, or per step with replan_every=1
    dm = state_datamodule(pretrain_data)
    batch = next(iter(dm.train_dataloader()))
    obs = {k: v[:2, -1].numpy() for k, v in batch["obs"].items()}
    for every, plans in ((None, 1), (1, H)):
        agent = policy.eval().make_agent(
            None if batch.get("task_emb") is None else batch["task_emb"][0].numpy(), replan_every=every
        )
        agent.reset(2)
        for _ in range(H):
            assert agent.act(obs).shape == (2, 4)
        assert agent.plans == 2 * plans
    # a checkpoint rebuilds the fitted representation: same tokens, same plan
    loaded = ChunkTokenPolicy.load_from_checkpoint(
        trainer.checkpoint_callback.best_model_path, map_location="cpu"
    )
    chunks = np.asarray(batch_chunks(batch["actions"][:, :H], batch["valid"][:, :H]))
    assert loaded.actions.encode(chunks) == policy.actions.encode(chunks)
    z = policy.batch_latent(batch)
    assert torch.allclose(loaded.eval().plan_chunks(z)[0], policy.plan_chunks(z)[0], atol=1e-6)


TINY_ROLLOUTS = end_rollouts(max_steps=20, test_episodes_per_task=0)
CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"


def _tiny_fit(config: str, data: Path, stage1: str, root: Path, *more: str) -> None:
    """A 3-step `prise fit` of a CPU config on the fixture's reach-v3 demos, rolled out twice."""
    from prise.cli.fit import cli_main

    cli_main(
        [
            "fit",
            "--config",
            str(CONFIGS / config),
            f"--trainer.default_root_dir={root}",
            "--trainer.max_steps=3",
            "--trainer.logger.init_args.project=t",
            f"--trainer.callbacks=[{json.dumps(TINY_ROLLOUTS)}]",
            f"--data.init_args.data_dir={data}",
            "--data.init_args.tasks=[reach-v3]",
            "--data.init_args.history=4",
            "--data.init_args.task_embedding=minilm",
            f"--model.init_args.pretrained={stage1}",
            "--checkpoint.every_n_train_steps=0",
            *more,
        ]
    )


def test_the_config_runs_a_representation_through_prise_fit(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.chdir(tmp_path)
    _tiny_fit(
        "chunk_tokens_state.yaml",
        pretrain_data,
        stage1_checkpoint(stage1_run),
        tmp_path / "runs",
        "--data.init_args.future=3",
        "--model.init_args.representation=bins",
        "--model.init_args.horizon=4",
        "--model.init_args.representation_options={bins: 16}",
        "--data.init_args.val_fraction=0.5",  # as a choice validates (the study's runs have none)
        "--trainer.val_check_interval=3",
        "--trainer.check_val_every_n_epoch=null",
    )
    run = tmp_path / "runs" / "bins-metaworld-reach-s0"
    results = json.loads((run / "eval" / "results.json").read_text())
    assert results["method"] == "bins" and results["evaluations"][-1]["tasks"]["reach-v3"]["episodes"] == 2
    # the validation numbers a choice compares (`prise-study --choose token_decoder`) are logged
    with (run / "metrics.csv").open() as f:
        logged = [row for row in csv.DictReader(f) if row.get("val/chunk_l1")]
    assert logged and all(
        float(r["val/chunk_l1"]) >= 0 and float(r["val/first_action_l1"]) >= 0 for r in logged
    )
    loaded = ChunkTokenPolicy.load_from_checkpoint(run / "checkpoints" / "last.ckpt", map_location="cpu")
    assert loaded.actions.bins == 16 and loaded.actions.horizon == 4


def test_a_tiny_comparison_runs_and_reports(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The representations study in miniature: PRISE and each chunk representation through `prise
    fit` on one stage I, then `prise-report`'s table with compression and cost beside success, and
    the figure of success against tokens per step."""
    from prise.report.tables import report

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.chdir(tmp_path)
    stage1, root = stage1_checkpoint(stage1_run), tmp_path / "runs"
    _tiny_fit("fewshot_state.yaml", pretrain_data, stage1, root, "--data.init_args.future=3")
    for name, options in (
        ("bins", "{bins: 16}"),
        ("fast", "{vocab_size: 256}"),
        ("fsq", "{fit_steps: 20}"),
        ("rvq", "{fit_steps: 20}"),
    ):
        _tiny_fit(
            "chunk_tokens_state.yaml",
            pretrain_data,
            stage1,
            root,
            "--data.init_args.future=3",
            f"--model.init_args.representation={name}",
            "--model.init_args.horizon=4",
            f"--model.init_args.representation_options={options}",
        )
    text = report([root], tmp_path / "report.md", reps=200, cost=True)
    for label in ("PRISE", "bins", "FAST", "FSQ (QueST)", "RVQ (VQ-BeT)"):
        assert f"| {label} |" in text
    for other in ("bins", "FAST", "FSQ (QueST)", "RVQ (VQ-BeT)"):
        assert f"PRISE > {other}" in text
    assert "tokens per step" in text  # the representations' compression, beside their success
    compression = text.splitlines().index(
        "| method | tokens per step | reconstruction L1 | malformed plans % | runs |"
    )
    rows = [row.split(" | ") for row in text.splitlines()[compression + 2 : compression + 7]]
    malformed = {row[0][2:]: row[3] for row in rows}
    assert malformed["PRISE"] == "-" and all(0 <= float(malformed[m]) <= 100 for m in ("bins", "FAST"))
    head = text.splitlines().index("| method | fit (s) | train steps/s | rollout steps/s | vs bare | runs |")
    rows = {row.split(" | ")[0][2:]: row.split(" | ") for row in text.splitlines()[head + 2 : head + 7]}
    assert set(rows) == {"PRISE", "bins", "FAST", "FSQ (QueST)", "RVQ (VQ-BeT)"}
    for label in ("bins", "FAST", "FSQ (QueST)", "RVQ (VQ-BeT)"):  # each run timed its own fit
        assert (
            rows[label][1] != "-" and float(rows[label][2]) > 0 and float(rows[label][3].replace(",", "")) > 0
        )
    assert "![report_tokens](report_tokens.png)" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "report_tokens.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("representation", ["fsq", "rvq"])
def test_loss_ft_decoder_is_the_l1_of_the_demo_chunk_decoded_from_its_own_tokens(
    stage1_run, pretrain_data: Path, representation: str
) -> None:
    spec = state_datamodule(pretrain_data).data_spec
    policy = chunk_token_policy(
        stage1_run, representation, H, {"fit_steps": 5}, data_spec=spec, ft_weight=2.0
    )
    frozen = chunk_token_policy(
        stage1_run, representation, H, {"fit_steps": 5}, data_spec=spec, finetune_representation=False
    )
    assert not any(p.requires_grad for p in frozen.actions.parameters())
    batch = next(iter(state_datamodule(pretrain_data).train_dataloader()))
    logged: dict[str, torch.Tensor] = {}
    policy.log_losses = lambda split, values, *a, **k: logged.update(values)  # type: ignore[method-assign]
    loss = policy._step(batch, "val")
    tokens, lengths = policy.target_tokens(batch)
    z = policy.batch_latent(batch)
    demo, valid = policy.demo_chunks(batch)
    # the differentiable decode of well-formed sequences is the rollout's decode
    decoded = policy.actions.decode(tokens.tolist(), z).actions
    assert torch.allclose(policy.actions.decode_tokens(tokens, z), decoded, atol=1e-6)
    expected = ((decoded - demo).abs().mean(-1) * valid).sum() / valid.sum()
    assert torch.allclose(logged["loss_ft_decoder"], expected, atol=1e-6)
    assert torch.allclose(loss, policy.decoder.loss(z, tokens, lengths) + 2.0 * expected, atol=1e-5)


def test_a_learned_representation_is_measured_as_fitted_also_after_fine_tuning(
    stage1_run, pretrain_data: Path
) -> None:
    # a run resumed from a checkpoint starts fit with RVQ's offset head fine-tuned on the task
    spec = state_datamodule(pretrain_data).data_spec
    policy = chunk_token_policy(stage1_run, "rvq", H, {"fit_steps": 30}, data_spec=spec)
    episodes = state_datamodule(pretrain_data).episodes("train")
    as_fitted = policy.measure_representation(episodes)
    with torch.no_grad():
        for p in policy.actions.finetuned_parameters():
            p.add_(0.5)
    moved = policy._as_fitted[0]
    policy._as_fitted[0] = policy.actions  # what the measurement read before: the module's own
    assert policy.measure_representation(episodes)["reconstruction_l1"] != as_fitted["reconstruction_l1"]
    policy._as_fitted[0] = moved
    assert policy.measure_representation(episodes) == as_fitted
