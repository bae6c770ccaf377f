"""Fidelity to the paper: each test fails on the behaviour that deviated from it (docs/FIDELITY.md)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from prise.actions.prise.decoders import DeterministicDecoder, GMMDecoder
from prise.actions.prise.network import NetworkSpec, PriseModel
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.data.datamodule import DemoDataModule
from prise.policies.prise.demo_latents import DemoLatents
from prise.policies.prise.skill_policy import SkillPolicy
from prise.policies.prise.token_decoder_loss import per_code_decoder_loss, per_token_decoder_loss
from tests.builders import FEWSHOT_TASK, quiet_trainer, stage1_checkpoint, state_datamodule


def test_l1_decoder_loss_sums_over_action_dimensions() -> None:
    """Paper Eq. 3: ||psi(z, e) - a||_1, a sum over the action's dimensions (not their mean)."""
    torch.manual_seed(0)
    dec = DeterministicDecoder(8, 4, action_dim=4, hidden_dim=16)
    z, e, a = torch.randn(5, 8), torch.randn(5, 4), torch.rand(5, 4) * 2 - 1
    expected = (dec(z, e) - a).abs().sum(-1)
    assert torch.allclose(dec.loss(z, e, a), expected)
    assert not torch.allclose(dec.loss(z, e, a), (dec(z, e) - a).abs().mean(-1))


@pytest.mark.parametrize("decoder", ["deterministic", "gmm"])
def test_per_code_decoder_loss_equals_the_direct_computation(decoder: str) -> None:
    """psi once per code and step, gathered per token == psi once per token and step."""
    torch.manual_seed(0)
    b, k, c, d, e, a, v, length = 12, 3, 10, 16, 8, 4, 60, 7
    dec = DeterministicDecoder(d, e, a, 32) if decoder == "deterministic" else GMMDecoder(d, e, a, 5, 32)
    z, actions = torch.randn(b, k + 1, d), torch.rand(b, k + 1, a) * 2 - 1
    codebook = torch.randn(c, e)
    valid = torch.ones(b, k + 1, dtype=torch.bool)
    valid[0, 2:] = valid[3, 1:] = False  # episode ends inside the window
    table, lengths = torch.randint(0, c, (v, length)), torch.randint(1, length + 1, (v,))
    fast = per_code_decoder_loss(
        lambda z, a: dec.loss_per_code(z, codebook, a), z, actions, valid, table, lengths, k
    )
    direct = per_token_decoder_loss(dec.loss, codebook, z, actions, valid, table, lengths, k)
    assert fast.shape == (b, v)
    assert torch.allclose(fast, direct, atol=1e-5, rtol=1e-5)
    fast.sum().backward()  # gradients flow through the shared first layer
    assert all(p.grad is not None for p in dec.parameters())


def _record(decoder: str, beta: float) -> dict[str, Any]:
    network = NetworkSpec(
        encoders={"state": "mlp"},
        latent_dim=16,
        depth=1,
        heads=2,
        code_dim=8,
        decoder=decoder,
        decoder_hidden=32,
    )
    spec = {
        "obs_shapes": {"state": [39]},
        "action_dim": 4,
        "task_emb_dim": 0,
        "history": 2,
        "future": 3,
        "tasks": [FEWSHOT_TASK],
    }
    return {
        "path": "in-memory",
        "network": network.to_dict(),
        "data_spec": spec,
        "beta": beta,
        "vocabulary": None,
    }


def test_gmm_finetuning_keeps_the_stage1_beta() -> None:
    """The authors' code scales the GMM's NLL by its loss coefficient (0.01) when fine-tuning too;
    the L1 decoder's term keeps weight 1."""
    gmm = SkillPolicy(stage1=_record("gmm", 0.01), vocabulary="codes")
    assert gmm.decoder_weight == 0.01
    assert SkillPolicy(stage1=_record("deterministic", 0.01), vocabulary="codes").decoder_weight == 1.0
    unit = SkillPolicy(stage1=_record("gmm", 0.01), vocabulary="codes", decoder_weight=1.0)
    unit.load_state_dict(gmm.state_dict())
    z, actions = torch.randn(6, 4, 16), torch.rand(6, 4, 4) * 2 - 1
    valid, logits = torch.ones(6, 4, dtype=torch.bool), torch.randn(6, 10)
    scaled = gmm.ft_decoder_loss(z, logits, actions, valid)
    assert torch.allclose(scaled, 0.01 * unit.ft_decoder_loss(z, logits, actions, valid), rtol=1e-5)


def _fewshot_dm(data: Path, **kw: Any) -> DemoDataModule:
    return state_datamodule(data, **{"batch_size": 16, **kw})


def test_cached_latents_give_the_same_losses(stage1_run, pretrain_data: Path) -> None:
    """Training on cached z_t (step-index batches) == re-encoding each observation window."""
    trainer, _ = stage1_run
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    dm = _fewshot_dm(pretrain_data)
    policy.relabel_demos(dm, cache_latents=True)
    batch = next(iter(dm.train_dataloader()))
    indices = {k: batch[k] for k in ("task_id", "episode", "step")}
    windows, cached = policy.losses(batch), policy.losses(indices)
    assert set(windows) == set(cached) == {"loss_ce", "loss_ft_decoder", "accuracy"}
    for name in windows:
        assert torch.allclose(windows[name], cached[name], atol=1e-5), name
    z, actions, valid = policy.demos.window(policy.demos.flat(indices), 3)
    assert torch.equal(actions, batch["actions"]) and torch.equal(valid, batch["valid"])
    # the datamodule then serves index-only batches
    dm.serve_step_indices()
    served = next(iter(dm.train_dataloader()))
    assert set(served) == {"task_id", "episode", "step"} and len(served["step"]) == 16


def _shard_worker(rank: int, world: int, init: str, data: str, ckpt: str, out: str) -> None:
    dist.init_process_group("gloo", init_method=init, rank=rank, world_size=world)
    policy = SkillPolicy(ckpt, mode="fewshot")
    dm = _fewshot_dm(Path(data))
    policy.relabel_demos(dm, cache_latents=True, rank=rank, world=world)
    torch.save({"targets": policy.demos.targets, "z": policy.demos.z}, f"{out}.{rank}")
    dist.destroy_process_group()


@pytest.mark.slow
def test_relabeling_is_sharded_across_ranks_then_shared(
    stage1_run, pretrain_data: Path, tmp_path: Path
) -> None:
    """Under DDP each rank encodes every other episode; after the exchange every rank holds the
    same tables as a single process."""
    trainer, _ = stage1_run
    ckpt = stage1_checkpoint(stage1_run)
    single = SkillPolicy(ckpt, mode="fewshot")
    single.relabel_demos(_fewshot_dm(pretrain_data), cache_latents=True)
    out = str(tmp_path / "tables")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    mp.spawn(_shard_worker, args=(2, f"file://{tmp_path / 'rdv'}", str(pretrain_data), ckpt, out), nprocs=2)
    for rank in (0, 1):
        got = torch.load(f"{out}.{rank}", weights_only=True)
        assert torch.equal(got["targets"], single.demos.targets)
        assert torch.allclose(got["z"], single.demos.z, atol=1e-6)


def test_a_share_encodes_only_its_episodes(stage1_run, pretrain_data: Path) -> None:
    """Without a process group, rank 1 of 2 keeps only its own episodes: the work is split."""
    trainer, _ = stage1_run
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    dm = _fewshot_dm(pretrain_data)
    tok = SkillTokenizer.codes_only(10)
    whole = DemoLatents.build(
        policy.encoder,
        policy.actions,
        [dm.episodes("train")],
        1,
        5,
        tok,
        "greedy",
        torch.device("cpu"),
        False,
    )
    half = DemoLatents.build(
        policy.encoder,
        policy.actions,
        [dm.episodes("train")],
        1,
        5,
        tok,
        "greedy",
        torch.device("cpu"),
        False,
        1,
        2,
    )
    assert (half.offsets >= 0).sum() == (whole.offsets >= 0).sum() // 2
    assert 0 < len(half.targets) < len(whole.targets)


def test_no_task_token_when_asked(state_data: Path) -> None:
    """task_embedding=none: the paper's MetaWorld models have no language input."""
    dm = DemoDataModule(state_data, ["reach-v3"], obs_keys={"state": "state"}, task_embedding="none")
    dm.setup()
    assert dm.data_spec["task_emb_dim"] == 0 and dm.eval_tasks()[0].embedding().shape == (0,)
    spec = dm.data_spec
    model = PriseModel(
        spec["obs_shapes"],
        spec["action_dim"],
        0,
        spec["history"],
        NetworkSpec(latent_dim=16, heads=2, decoder_hidden=32),
    )
    assert model.obs_encoder.num_modalities == 1  # the state token only
    batch = next(iter(dm.train_dataloader()))
    assert batch["task_emb"].shape[-1] == 0
    assert model.window_latents(batch["obs"], batch["task_emb"]).shape[-1] == 16


def test_metaworld_refuses_more_than_its_path_length() -> None:
    from prise.envs.factory import make_env

    with pytest.raises(ValueError, match="exceeds MetaWorld's path length"):
        make_env("reach-v3", {"type": "metaworld"}, 0, max_steps=600)


@pytest.mark.parametrize("decoder", ["deterministic", "gmm"])
def test_zeta_is_zero_when_the_decoder_ignores_the_code(decoder: str) -> None:
    from prise.actions.prise.code_collapse import code_collapse_zeta

    torch.manual_seed(0)
    dec = DeterministicDecoder(8, 4, 3, 16) if decoder == "deterministic" else GMMDecoder(8, 4, 3, 3, 16)
    z, codebook = torch.randn(20, 8), torch.randn(5, 4) * 3
    distinct = code_collapse_zeta(dec, z, codebook, samples=16)
    assert distinct > 0.01
    with torch.no_grad():
        dec.net[0].weight[:, 8:] = 0  # the code's columns of the first layer: psi ignores e
    collapsed = code_collapse_zeta(dec, z, codebook, samples=16)
    assert abs(collapsed) < 1e-4 and collapsed < distinct / 100


def test_pretraining_without_forward_dynamics_drops_loss_dyn() -> None:
    spec = NetworkSpec(latent_dim=16, depth=1, heads=2, code_dim=8, decoder_hidden=32)
    model = PriseModel({"state": (5,)}, 3, 0, 2, spec)
    batch = {
        "obs": {"state": torch.randn(4, 5, 5)},
        "actions": torch.rand(4, 4, 3),
        "valid": torch.ones(4, 4, dtype=torch.bool),
    }
    assert float(model.pretrain_losses(batch)["loss_dyn"]) != 0.0
    off = model.pretrain_losses(batch, dynamics=False)
    assert float(off["loss_dyn"]) == 0.0 and float(off["loss_act_decode"]) > 0


def test_rollouts_every_n_steps(stage1_run, pretrain_data: Path, tmp_path: Path) -> None:
    """The paper's schedule: an evaluation every N optimizer steps (here 3 of 6), not per epoch."""
    import json

    from prise.training.callbacks.rollout_evaluation import RolloutEvaluation

    trainer, _ = stage1_run
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    evaluation = RolloutEvaluation(
        episodes_per_task=1, every_n_steps=3, num_envs=1, workers=0, max_steps=5, video=False
    )
    fit = quiet_trainer(tmp_path, max_steps=6, callbacks=[evaluation], enable_checkpointing=False)
    fit.fit(policy, datamodule=_fewshot_dm(pretrain_data, batch_size=64))  # a few steps per epoch
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert [e["step"] for e in results["evaluations"] if e["source"] == "fit"] == [3, 6] and results[
        "finished"
    ]
