"""Stage III: relabeling, the few-shot loss's gradients, rollouts and results.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from lightning.pytorch.loggers import CSVLogger

from prise.actions.prise.network import NetworkSpec
from prise.core.video_file import VideoReader
from prise.policies.bc.policy import BCPolicy
from prise.policies.prise.skill_policy import SkillPolicy
from prise.training.callbacks.rollout_evaluation import RolloutEvaluation
from tests.builders import FEWSHOT_TASK, fit_with_rollouts, quiet_trainer, stage1_checkpoint, state_datamodule


def test_relabeled_targets_follow_the_tokenizer(stage1_run, pretrain_data: Path) -> None:
    for vocabulary in ("bpe", "codes"):
        policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="multitask", vocabulary=vocabulary)
        dm = state_datamodule(pretrain_data)
        policy.relabel_demos(dm)
        ep = dm.episodes("train")[2]
        z = policy.encoder.episode_latents(ep["obs"], ep["task_emb"])
        codes = policy.actions.step_codes(z, ep["actions"]).numpy()
        expected = policy.tokenizer.relabel(codes, "greedy") if vocabulary == "bpe" else codes
        batch = {
            "task_id": torch.zeros(len(codes), dtype=torch.long),
            "episode": torch.full((len(codes),), ep["episode"]),
            "step": torch.arange(len(codes)),
        }
        assert policy.target_tokens(batch).tolist() == expected.tolist()


def _favour(policy: SkillPolicy, token: int) -> None:
    """Make pi's head prefer ``token`` for every latent."""
    last = [m for m in policy.head.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.bias[token] = 1e4


def test_pi_chooses_among_the_demos_target_tokens(stage1_run, pretrain_data: Path) -> None:
    """The authors' token set (train_prise.py sizes pi over the tokens of the relabeled demos): a
    token no demo step is labelled with is never picked, nor weighed in Eq. 6, however pi rates it."""
    dm = state_datamodule(pretrain_data)
    policies = {}
    for token_set in ("targets", "vocabulary"):
        torch.manual_seed(0)
        policies[token_set] = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", token_set=token_set)
        policies[token_set].relabel_demos(dm)
    restricted, everything = policies["targets"], policies["vocabulary"]
    allowed = set(torch.nonzero(restricted.allowed_tokens).flatten().tolist())
    assert allowed == set(restricted.demos.targets.tolist()) and len(allowed) < len(restricted.tokenizer)
    assert bool(everything.allowed_tokens.all())
    outside = next(t for t in range(len(restricted.tokenizer)) if t not in allowed)
    for policy in policies.values():
        _favour(policy, outside)
    z = torch.randn(16, restricted.encoder.latent_dim)
    assert set(restricted.pick_tokens(z).tolist()) <= allowed
    assert set(everything.pick_tokens(z).tolist()) == {outside}  # the earlier behaviour
    batch = next(iter(dm.train_dataloader()))
    out = restricted.losses(batch)
    assert torch.isfinite(out["loss_ft_decoder"]) and float(out["loss_ce"]) < 100  # outside has no weight
    assert float(everything.losses(batch)["loss_ce"]) > 1000
    # the set travels with the module's weights (a checkpoint rolls out with it, no demos needed)
    fresh = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    fresh.load_state_dict(restricted.state_dict())
    assert torch.equal(fresh.allowed_tokens, restricted.allowed_tokens)


def test_fewshot_gradients_reach_pi_and_psi(stage1_run, pretrain_data: Path) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    dm = state_datamodule(pretrain_data)
    policy.relabel_demos(dm)
    batch = next(iter(dm.train_dataloader()))
    out = policy.losses(batch)
    assert set(out) == {"loss_ce", "loss_ft_decoder", "accuracy"}
    out["loss_ft_decoder"].backward()  # the expectation under pi alone reaches both
    assert policy.head.net[0].weight.grad.abs().sum() > 0
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in policy.actions.decoder.parameters())
    assert all(p.grad is None for p in policy.encoder.obs_encoder.parameters())  # the encoder is frozen
    assert all(not p.requires_grad for p in policy.actions.quantizer.parameters())


def test_first_action_l1_is_the_error_of_the_action_pi_would_play(stage1_run, pretrain_data: Path) -> None:
    """The budget choice's validation number: psi(z_t, first code of pi's token) against a_t, so it
    follows pi's choice (a favoured token's first code) and is what a rollout would play."""
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    dm = state_datamodule(pretrain_data)
    policy.relabel_demos(dm)
    batch = next(iter(dm.train_dataloader()))
    z, actions, _ = policy.batch_latents(batch)
    by_code = [
        float((policy.decode(z[:, 0], torch.full((len(z),), c)) - actions[:, 0]).abs().mean())
        for c in range(policy.actions.quantizer.num_codes)
    ]
    allowed = torch.nonzero(policy.allowed_tokens).flatten().tolist()
    firsts = {int(policy.codes_table[t, 0]) for t in allowed}
    assert len(firsts) > 1  # tokens that start with different codes play different actions
    bias = [m for m in policy.head.modules() if isinstance(m, torch.nn.Linear)][-1].bias
    original = bias.detach().clone()
    for token in allowed[:12]:
        _favour(policy, token)
        got = float(policy.first_action_l1(batch))
        assert got == pytest.approx(by_code[int(policy.codes_table[token, 0])], rel=1e-5)
        with torch.no_grad():
            bias.copy_(original)


def test_bc_first_action_l1_is_its_l1_loss_per_action_dimension(pretrain_data: Path) -> None:
    model = BCPolicy(
        network=NetworkSpec(encoders={"state": "mlp"}, latent_dim=32, depth=1, heads=2, decoder_hidden=64),
        data_spec=state_datamodule(pretrain_data).data_spec,
    ).eval()
    dm = state_datamodule(pretrain_data)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert bool(batch["valid"][:, 0].all())
    obs = {k: v[:, : model.history] for k, v in batch["obs"].items()}
    with torch.no_grad():
        z = model.latent_from_tokens(model.step_tokens(obs, batch.get("task_emb")))
        loss_act = model.head.loss(z, z.new_zeros(len(z), model.code_dim), batch["actions"][:, 0]).mean()
    action_dim = batch["actions"].shape[-1]
    got = model.first_action_l1(z, batch["actions"][:, 0])
    assert float(got) * action_dim == pytest.approx(float(loss_act), rel=1e-5)  # the head's L1 sums dims


def test_fewshot_without_bpe(stage1_run, pretrain_data: Path) -> None:
    """With single-code tokens, the decoder loss covers one step whatever K is: only a_t counts."""
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", vocabulary="codes", horizon=3)
    dm = state_datamodule(pretrain_data)
    policy.relabel_demos(dm)
    assert len(policy.tokenizer) == 10 and policy.token_lengths.max() == 1
    batch = next(iter(dm.train_dataloader()))
    z = policy.encoder.window_latents(batch["obs"], batch["task_emb"])
    logits = policy.head(z[:, 0])
    base = policy.ft_decoder_loss(z, logits, batch["actions"], batch["valid"])
    later = batch["actions"].clone()
    later[:, 1:] = -later[:, 1:]  # a_{t+1}, a_{t+2}, a_{t+3} changed: no effect
    assert torch.equal(policy.ft_decoder_loss(z, logits, later, batch["valid"]), base)
    first = batch["actions"].clone()
    first[:, 0] = -first[:, 0]  # a_t changed: the loss moves
    assert not torch.allclose(policy.ft_decoder_loss(z, logits, first, batch["valid"]), base)
    # with BPE, tokens longer than one code reach a_{t+1}
    bpe = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", vocabulary="bpe", horizon=3)
    bpe.encoder.load_state_dict(policy.encoder.state_dict())
    bpe.actions.load_state_dict(policy.actions.state_dict())
    z, logits = bpe.encoder.window_latents(batch["obs"], batch["task_emb"]), bpe.head(z[:, 0])
    assert not torch.allclose(
        bpe.ft_decoder_loss(z, logits, later, batch["valid"]),
        bpe.ft_decoder_loss(z, logits, batch["actions"], batch["valid"]),
    )


def test_multitask_trains_only_the_token_head(stage1_run) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="multitask")
    trainable = {n for n, p in policy.named_parameters() if p.requires_grad}
    assert trainable and all(n.startswith("head.") for n in trainable)


def test_mismatched_data_is_a_clear_error(stage1_run, pretrain_data: Path) -> None:
    with pytest.raises(
        ValueError, match="does not match the stage-I checkpoint.*history: checkpoint 4, data 6"
    ):
        SkillPolicy(
            stage1_checkpoint(stage1_run), data_spec=state_datamodule(pretrain_data, history=6).data_spec
        )


def test_rollout_reports_success_and_video(
    stage1_run, pretrain_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trainer = fit_with_rollouts(
        SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", lr=1e-3), pretrain_data, tmp_path
    )
    said = capsys.readouterr().out  # what runs, then its success rate and time
    assert f"eval step {trainer.global_step}: rolling out 1 task(s) x 1 episode(s) ..." in said
    run = Path(trainer.log_dir)
    results = json.loads((run / "eval" / "results.json").read_text())
    assert results["method"] == "prise" and results["seed"] == 0 and results["episodes_per_task"] == 1
    (evaluation, selected, test) = results["evaluations"]  # after epoch 1 = the end: evaluated once
    assert evaluation["step"] == trainer.global_step and evaluation["epoch"] == 0
    # the one evaluation is both the selected and the final checkpoint: scored once on test episodes
    assert [selected["source"], test["source"]] == ["test_selected", "test_final"]
    assert selected["tasks"] == test["tasks"] and selected["step"] == test["step"] == evaluation["step"]
    task = evaluation["tasks"][FEWSHOT_TASK]
    assert task["episodes"] == 1 and task["success_rate"] in (0.0, 1.0) and 1 <= task["mean_length"] <= 40
    assert results["final_mean_success"] == evaluation["mean_success"] == task["success_rate"]
    assert results["best_mean_success"] >= results["final_mean_success"]
    # a token holds one code or more: at most one token per step, and BPE's merges make it fewer
    measured = results["representation"]
    assert 0 < measured["tokens_per_step"] < 1 and measured["reconstruction_l1"] > 0
    rate = f"{100 * evaluation['mean_success']:.1f}%"
    assert f"eval step {trainer.global_step}: mean success {rate} over 1 task(s) (best so far {rate})" in said
    video = next((run / "eval" / "videos").glob(f"{FEWSHOT_TASK}_step*.mp4"))
    # the first frame, then one after every step, rendered at 128 px for a state policy's video
    n = 1 + (task["mean_length"] if task["success_rate"] else 40)
    reader = VideoReader(video, fps=20)
    try:
        frames = reader.read(0.0, int(n))
    finally:
        reader.close()
    assert frames.shape[1:] == (128, 128, 3) and frames[:, 30:].std() > 10  # a real picture of the scene

    # `validate` of a checkpoint in a new Trainer (as `prise validate --ckpt_path` does) runs the
    # same evaluation, appends it under the checkpoint's step, and keeps the run marked finished.
    ckpt = trainer.checkpoint_callback.best_model_path
    evaluation = RolloutEvaluation(episodes_per_task=1, num_envs=1, workers=0, max_steps=40)
    fresh = quiet_trainer(logger=CSVLogger(tmp_path, name="fs", version=run.name), callbacks=[evaluation])
    fresh.validate(trainer.lightning_module, datamodule=trainer.datamodule, ckpt_path=ckpt, verbose=False)
    after = json.loads((run / "eval" / "results.json").read_text())
    assert [e["step"] for e in after["evaluations"]] == [trainer.global_step] * 4 and after["finished"]
    assert [e["source"] for e in after["evaluations"]] == ["fit", "test_selected", "test_final", "validate"]


def test_bc_baseline_rolls_out(pretrain_data: Path, tmp_path: Path) -> None:
    model = BCPolicy(
        network=NetworkSpec(encoders={"state": "mlp"}, latent_dim=32, depth=1, heads=2, decoder_hidden=64),
        lr=1e-3,
        data_spec=state_datamodule(pretrain_data).data_spec,
    )
    trainer = fit_with_rollouts(model, pretrain_data, tmp_path)
    results = json.loads((Path(trainer.log_dir) / "eval" / "results.json").read_text())
    task = results["evaluations"][0]["tasks"][FEWSHOT_TASK]
    assert results["method"] == "bc_scratch" and task["episodes"] == 1
    # an episode ends at success or at max_steps: a failure plays all 40 steps
    assert task["success_rate"] in (0.0, 1.0) and task["successes"] == int(task["success_rate"])
    assert (1 <= task["mean_length"] < 40) if task["success_rate"] else task["mean_length"] == 40
    assert results["final_mean_success"] == task["success_rate"]


class _AutocastRecorder(BCPolicy):
    """Notes, at every act of its agents, whether bf16 autocast is on."""

    def make_agent(self, task_emb):
        agent = super().make_agent(task_emb)
        act = agent.act

        def recording_act(obs, idx=None):
            self.autocast.append(torch.is_autocast_enabled("cpu"))
            return act(obs, idx)

        agent.act = recording_act
        return agent


@pytest.mark.parametrize(("precision", "autocast"), [("32-true", False), ("bf16-mixed", True)])
def test_rollouts_act_at_the_trainers_precision(
    pretrain_data: Path, tmp_path: Path, precision: str, autocast: bool
) -> None:
    dm = state_datamodule(pretrain_data)
    model = _AutocastRecorder(
        network=NetworkSpec(encoders={"state": "mlp"}, latent_dim=32, depth=1, heads=2, decoder_hidden=64),
        data_spec=dm.data_spec,
    )
    model.autocast = []
    evaluation = RolloutEvaluation(episodes_per_task=1, num_envs=1, workers=0, max_steps=5, video=False)
    trainer = quiet_trainer(tmp_path, precision=precision, callbacks=[evaluation])
    trainer.validate(model, datamodule=dm, verbose=False)
    assert len(model.autocast) == 5 and set(model.autocast) == {autocast}


def test_an_unreadable_results_file_is_kept_beside(pretrain_data: Path, tmp_path: Path) -> None:
    junk = tmp_path / "fs" / "run" / "eval" / "results.json"
    junk.parent.mkdir(parents=True)
    junk.write_text("{ not json")
    model = BCPolicy(
        network=NetworkSpec(encoders={"state": "mlp"}, latent_dim=32, depth=1, heads=2, decoder_hidden=64),
        data_spec=state_datamodule(pretrain_data).data_spec,
    )
    trainer = fit_with_rollouts(model, pretrain_data, tmp_path, version="run")
    assert Path(trainer.log_dir) == junk.parent.parent
    assert (junk.parent / "results.unreadable.json").read_text() == "{ not json"  # the user's file, kept
    assert json.loads(junk.read_text())["method"] == "bc_scratch"


def test_the_representation_is_measured_as_stage_one_left_it_also_after_fine_tuning(
    stage1_run, pretrain_data: Path
) -> None:
    # a run resumed from a checkpoint starts fit with psi fine-tuned: results.json once reported
    # that psi's reconstruction (0.007-0.035 against 0.25-0.34 for the same stage I and demos)
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    episodes = state_datamodule(pretrain_data).episodes("train")
    as_stage1 = policy.measure_representation(episodes)
    z, codes = torch.zeros(2, policy.encoder.latent_dim), torch.zeros(2, dtype=torch.long)
    decoded = policy.decode(z, codes)
    with torch.no_grad():
        for p in policy.actions.finetuned_parameters():  # as few-shot fine-tuning moves psi
            p.add_(0.5)
    assert not torch.allclose(policy.decode(z, codes), decoded)
    assert policy.measure_representation(episodes) == as_stage1
