"""ACT (Zhao et al., 2023): the chunk loss and its masking, the KL term, temporal ensembling, a
fit with rollouts, and a checkpoint that stands alone."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from prise.actions.prise.network import NetworkSpec
from prise.policies.act.agent import ChunkAgent
from prise.policies.act.network import ActNetwork, chunk_l1, kl_to_standard_normal
from prise.policies.act.policy import ActPolicy
from tests.builders import FEWSHOT_TASK, fit_with_rollouts, stage1_checkpoint, state_datamodule

SMALL = {
    "hidden_dim": 32,
    "style_dim": 8,
    "encoder_layers": 1,
    "decoder_layers": 1,
    "heads": 2,
    "dropout": 0.0,
}
NETWORK = NetworkSpec(encoders={"state": "mlp"}, latent_dim=32, depth=1, heads=2, decoder_hidden=32)


def test_chunk_l1_masks_steps_past_the_episode_end() -> None:
    pred, target = torch.zeros(2, 4, 3), torch.ones(2, 4, 3)
    target[0, 2:] = 100.0  # past sample 0's episode end: must not count
    valid = torch.tensor([[True, True, False, False], [True, True, True, True]])
    assert float(chunk_l1(pred, target, valid)) == pytest.approx(1.0)  # 6 valid steps, error 1 each
    assert float(chunk_l1(pred, target, torch.ones_like(valid))) > 10


def test_kl_term() -> None:
    mu, logvar = torch.zeros(5, 8), torch.zeros(5, 8)
    assert float(kl_to_standard_normal(mu, logvar)) == 0.0  # q is the prior
    # KL(N(1, e^1) || N(0, 1)) = 0.5 (e - 1 - 1 + 1) per dimension, summed over 8
    expected = 8 * 0.5 * (math.e + 1 - 1 - 1)
    assert float(kl_to_standard_normal(torch.ones(5, 8), torch.ones(5, 8))) == pytest.approx(
        expected, rel=1e-6
    )


def test_network_shapes_and_the_style_encoder_ignores_padding() -> None:
    torch.manual_seed(0)
    net = ActNetwork(token_dim=16, action_dim=3, chunk_size=5, memory_tokens=3, **SMALL).eval()
    memory, z, actions = torch.randn(4, 3, 16), torch.randn(4, 16), torch.randn(4, 5, 3)
    valid = torch.ones(4, 5, dtype=torch.bool)
    valid[:, 3:] = False
    pred, mu, logvar = net(memory, z, actions, valid)
    assert pred.shape == (4, 5, 3) and mu.shape == logvar.shape == (4, 8)
    changed = actions.clone()
    changed[:, 3:] = 50.0  # padded actions do not move the style posterior
    assert torch.allclose(net.style(z, changed, valid)[0], mu, atol=1e-5)
    assert net.act(memory).shape == (4, 5, 3)


class _CountingPolicy:
    """Query q of an environment returns the chunk [10 q, 10 q + 1, ..., 10 q + k - 1] (1-d actions)."""

    def __init__(self, k: int) -> None:
        self.k, self.queries = k, 0

    def step_tokens(self, obs, task_emb):
        return torch.zeros(next(iter(obs.values())).shape[0], 1, 1, 2)

    def chunk_from_tokens(self, tokens):
        q, self.queries = self.queries, self.queries + 1
        return (10.0 * q + torch.arange(self.k, dtype=torch.float32))[None, :, None].expand(
            tokens.shape[0], -1, 1
        )


def test_temporal_ensembling_matches_a_hand_computed_example() -> None:
    m = 0.01
    agent = ChunkAgent(
        _CountingPolicy(3), None, history=2, chunk_size=3, temporal_ensemble=True, ensemble_coeff=m
    )
    agent.reset(1)
    obs = {"state": np.zeros((1, 4), np.float32)}
    got = [float(agent.act(obs)[0, 0]) for _ in range(4)]
    w = [1.0, math.exp(-m), math.exp(-2 * m)]  # oldest chunk first
    expected = [
        0.0,  # chunk 0, its step 0
        (w[0] * 1 + w[1] * 10) / (w[0] + w[1]),  # chunk 0 step 1, chunk 1 step 0
        (w[0] * 2 + w[1] * 11 + w[2] * 20) / sum(w),  # chunks 0, 1, 2
        (w[0] * 12 + w[1] * 21 + w[2] * 30) / sum(w),  # chunk 0 is used up
    ]
    assert got == pytest.approx(expected)
    plain = ChunkAgent(_CountingPolicy(3), None, history=2, chunk_size=3, temporal_ensemble=False)
    plain.reset(1)
    assert [float(plain.act(obs)[0, 0]) for _ in range(4)] == [0.0, 1.0, 2.0, 10.0]  # a query per chunk


def test_too_short_windows_are_a_clear_error(pretrain_data: Path) -> None:
    with pytest.raises(ValueError, match="set data.init_args.future=9"):
        ActPolicy(
            network=NETWORK, chunk_size=10, data_spec=state_datamodule(pretrain_data).data_spec, **SMALL
        )


@pytest.mark.parametrize("pretrained", [False, True])
def test_act_fits_rolls_out_and_stands_alone(
    stage1_run, pretrain_data: Path, tmp_path: Path, pretrained: bool
) -> None:
    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    model = ActPolicy(
        str(stage1) if pretrained else None,
        network=NETWORK,
        chunk_size=4,
        lr=1e-3,
        data_spec=state_datamodule(pretrain_data).data_spec,
        **SMALL,
    )
    trainer = fit_with_rollouts(model, pretrain_data, tmp_path)
    run = Path(trainer.log_dir)
    results = json.loads((run / "eval" / "results.json").read_text())
    task = results["evaluations"][0]["tasks"][FEWSHOT_TASK]
    assert results["method"] == ("act_pretrained" if pretrained else "act") and task["episodes"] == 1
    assert task["success_rate"] in (0.0, 1.0) and 1 <= task["mean_length"] <= 40
    losses = model.losses(next(iter(trainer.datamodule.train_dataloader())))
    assert set(losses) == {"loss_act_chunk", "loss_kl"} and all(torch.isfinite(v) for v in losses.values())
    stage1.unlink()  # the checkpoint alone rebuilds the policy
    loaded = ActPolicy.load_from_checkpoint(
        trainer.checkpoint_callback.best_model_path, map_location="cpu"
    ).eval()
    window = torch.randn(2, 4, loaded.obs_encoder.num_modalities, loaded.obs_encoder.embed_dim)
    model.eval()
    assert torch.allclose(loaded.chunk_from_tokens(window), model.chunk_from_tokens(window), atol=1e-6)
    assert loaded.eval_tasks[0].name == FEWSHOT_TASK


def test_first_action_l1_is_the_test_time_first_action_error(pretrain_data: Path) -> None:
    dm = state_datamodule(pretrain_data)
    model = ActPolicy(network=NETWORK, chunk_size=4, data_spec=dm.data_spec, **SMALL).eval()
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    obs = {k: v[:, : model.history] for k, v in batch["obs"].items()}
    first = model.chunk_from_tokens(model.step_tokens(obs, batch.get("task_emb")))[:, 0]
    want = (first - batch["actions"][:, 0]).abs().mean()
    got = model.first_action_l1(batch)
    assert torch.allclose(got, want) and torch.equal(got, model.first_action_l1(batch))  # s = 0: no sampling
