"""Shapes and gradients of the torch modules (no Lightning involved)."""

from __future__ import annotations

import pytest
import torch

from prise.actions.prise.action_encoder import ActionEncoder
from prise.actions.prise.decoders import DeterministicDecoder, GMMDecoder
from prise.actions.prise.latent_dynamics import BYOLHeads, LatentDynamics
from prise.actions.prise.network import NetworkSpec, PriseModel
from prise.actions.prise.quantizer import VectorQuantizer, codes_used, perplexity
from prise.nn.drq_encoder import DrQEncoder
from prise.nn.observation_encoder import ObservationEncoder
from prise.nn.resnet_film import ResNetFiLMEncoder
from prise.nn.temporal_transformer import TemporalTransformer, block_causal_mask


def _has_grad(module: torch.nn.Module) -> bool:
    return all(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters() if p.requires_grad)


def test_drq_encoder() -> None:
    enc = DrQEncoder((84, 84, 3), out_dim=32)
    assert [m.out_channels for m in enc.convnet if isinstance(m, torch.nn.Conv2d)] == [32, 32, 32, 32]
    out = enc(torch.randint(0, 256, (5, 84, 84, 3), dtype=torch.uint8))
    assert out.shape == (5, 32) and out.abs().max() <= 1  # LayerNorm + Tanh
    out.sum().backward()
    assert _has_grad(enc)


def test_resnet_film_encoder_is_conditioned_on_the_task() -> None:
    enc = ResNetFiLMEncoder((64, 64, 3), task_emb_dim=8, out_dim=16, keypoints=4)
    torch.nn.init.normal_(enc.films[0].proj.weight)  # FiLM starts as the identity; make it act
    frames = torch.randint(0, 256, (2, 64, 64, 3), dtype=torch.uint8).expand(2, 64, 64, 3).clone()
    frames[1] = frames[0]
    out = enc(frames, torch.randn(2, 8))
    assert out.shape == (2, 16) and not torch.allclose(out[0], out[1])  # same frame, other task
    out.sum().backward()
    assert enc.films[0].proj.weight.grad is not None and enc.stem[0].weight.grad is not None


def test_observation_encoder_tokens() -> None:
    enc = ObservationEncoder({"rgb": (84, 84, 3), "proprio": (8,)}, task_emb_dim=6, embed_dim=16)
    assert enc.kinds == {"rgb": "drq", "proprio": "mlp"} and enc.num_modalities == 3
    obs = {
        "rgb": torch.randint(0, 256, (2, 4, 84, 84, 3), dtype=torch.uint8),
        "proprio": torch.randn(2, 4, 8),
    }
    tokens = enc(obs, torch.randn(2, 6))
    assert tokens.shape == (2, 4, 3, 16)
    with pytest.raises(ValueError, match="camera"):
        ObservationEncoder({"rgb": (84, 84, 3)}, 0, 16, encoders={"camera": "drq"})


def test_block_causal_mask() -> None:
    m = block_causal_mask(3, 2)
    # token (step 1, modality 0) sees steps 0-1 (both modalities), not step 2
    assert m[2].tolist() == [False, False, False, False, True, True]
    assert not m[:2, :2].any() and m[0, 2:].all()


def test_transformer_is_causal_across_steps() -> None:
    tr = TemporalTransformer(embed_dim=16, context=5, modalities=2, depth=2, heads=4, dropout=0.0).eval()
    x = torch.randn(1, 5, 2, 16)
    y = x.clone()
    y[:, 3:] += torch.randn(1, 2, 2, 16)  # change only the future
    assert torch.allclose(tr(x)[:, :3], tr(y)[:, :3], atol=1e-5)
    assert not torch.allclose(tr(x)[:, 3:], tr(y)[:, 3:])
    assert tr.latest(x).shape == (1, 16)


def test_latest_equals_the_full_forward_at_the_last_step() -> None:
    tr = TemporalTransformer(embed_dim=16, context=5, modalities=2, depth=3, heads=4, dropout=0.0).eval()
    x = torch.randn(4, 5, 2, 16)
    with torch.no_grad():  # the inference fast path, as in rollouts
        assert torch.allclose(tr.latest(x), tr(x)[:, -1], atol=1e-5)
    assert torch.allclose(tr.latest(x[:, :3]), tr(x[:, :3])[:, -1], atol=1e-5)  # autograd path
    tr.train()  # training also calls latest; dropout is 0 here, so it must still agree
    assert torch.allclose(tr.latest(x), tr(x)[:, -1], atol=1e-5)


def test_quantizer_straight_through_and_usage() -> None:
    vq = VectorQuantizer(num_codes=4, code_dim=3, beta=0.25, restart_dead_codes=False)
    q = torch.randn(7, 3, requires_grad=True)
    e, codes, loss = vq(q)
    assert torch.allclose(e, vq.embed(codes)) and codes.shape == (7,)
    (e.sum() + loss).backward()
    assert q.grad is not None and torch.allclose(
        q.grad, torch.ones(7, 3) + 0.25 * 2 * (q - vq.embed(codes)).detach() / (3 * 7)
    )
    assert vq.codebook.weight.grad is not None  # the codebook term trains the codes
    counts = vq.code_counts(codes)
    assert counts.sum() == 7 and 1.0 <= perplexity(counts) <= 4.0
    assert len(vq.record_usage(counts)) == 0 and vq.counts.sum() == 7  # no restarts asked for


def test_quantizer_restarts_dead_codes() -> None:
    vq = VectorQuantizer(
        num_codes=4, code_dim=2, restart_dead_codes=True, dead_threshold=0.2, usage_decay=0.0
    )
    with torch.no_grad():
        vq.codebook.weight.copy_(torch.tensor([[0.0, 0.0], [50.0, 50.0], [60.0, 60.0], [70.0, 70.0]]))
    q = torch.randn(64, 2) * 0.1  # every query lands on code 0
    _, codes, _ = vq(q)
    dead = vq.record_usage(vq.code_counts(codes))
    assert dead.tolist() == [1, 2, 3]
    vq.restart_codes(dead, q[:3])
    assert vq.codebook.weight[1:].abs().max() < 1.0  # the unused codes moved onto the data


def test_perplexity_and_codes_used() -> None:
    assert perplexity(torch.tensor([5.0, 5.0, 5.0, 5.0])).item() == pytest.approx(4.0)
    assert perplexity(torch.tensor([9.0, 0.0, 0.0])).item() == pytest.approx(1.0)
    assert codes_used(torch.tensor([990.0, 9.0, 1.0, 0.0])) == 1  # codes under 1% of steps do not count


def test_heads_shapes_and_gradients() -> None:
    z, a = torch.randn(4, 16, requires_grad=True), torch.rand(4, 3) * 2 - 1
    q = ActionEncoder(16, 3, 8)(z, a)
    assert q.shape == (4, 8)
    q.sum().backward()
    assert z.grad is None  # sg(z): the action encoder does not train the state encoder
    dyn, byol = LatentDynamics(16, 8), BYOLHeads(16, proj_dim=8)
    z2 = torch.randn(4, 16, requires_grad=True)
    nxt = dyn(z2, torch.randn(4, 8))
    loss = byol.loss(nxt, torch.randn(4, 16))
    assert nxt.shape == (4, 16) and loss.shape == (4,) and (loss.abs() <= 1).all()
    loss.sum().backward()
    assert z2.grad is not None and _has_grad(byol.predictor)


@pytest.mark.parametrize("cls", [DeterministicDecoder, GMMDecoder])
def test_decoders_fit_a_target(cls: type) -> None:
    torch.manual_seed(0)
    dec = cls(8, 4, 2)
    z, e = torch.randn(32, 8), torch.randn(32, 4)
    a = torch.tanh(z[:, :2])
    opt = torch.optim.Adam(dec.parameters(), lr=3e-3)
    first = dec.loss(z, e, a).mean().item()
    for _ in range(200):
        opt.zero_grad()
        dec.loss(z, e, a).mean().backward()
        opt.step()
    assert dec.loss(z, e, a).mean().item() < first - 0.2
    act = dec.act(z, e)
    assert act.shape == (32, 2) and act.abs().max() <= 1
    assert (act - a).abs().mean() < 0.2


def _tiny_model(**kw) -> PriseModel:
    spec = NetworkSpec(
        latent_dim=16, depth=1, heads=2, dropout=0.0, num_codes=4, code_dim=8, decoder_hidden=32, **kw
    )
    return PriseModel({"state": (5,)}, action_dim=2, task_emb_dim=3, history=3, spec=spec)


def _batch(b: int = 6, steps: int = 5) -> dict:  # type: ignore[type-arg]
    return {
        "obs": {"state": torch.randn(b, steps, 5)},
        "actions": torch.rand(b, steps - 2, 2) * 2 - 1,
        "valid": torch.tensor([[True, True, False]] * b),
        "task_emb": torch.randn(b, 3),
    }


def test_straight_through_reaches_the_state_encoder() -> None:
    model = _tiny_model()
    out = model.pretrain_losses(_batch())
    assert out["codes"].shape == (12,)  # 6 windows x 2 valid steps
    out["loss_act_decode"].backward()
    # psi(z, e) trains G through z; through e (straight-through) it trains the action encoder.
    assert _has_grad(model.obs_encoder) and _has_grad(model.action_encoder)
    model.zero_grad()
    model.pretrain_losses(_batch())["loss_dyn"].backward()
    assert _has_grad(model.dynamics) and model.action_encoder.net[0].weight.grad.abs().sum() > 0


def test_episode_codes_match_window_codes() -> None:
    model = _tiny_model().eval()
    obs, actions, emb = {"state": torch.randn(9, 5)}, torch.rand(9, 2), torch.randn(3)
    codes = model.step_codes(model.episode_latents(obs, emb, chunk=4), actions)
    assert codes.shape == (9,)
    for t in (0, 4, 8):  # the same step through the training-window path
        idx = torch.clamp(torch.arange(t - 2, t + 1), 0, 8)
        z = model.transformer.latest(model.obs_encoder({"state": obs["state"][idx][None]}, emb[None]))
        assert model.quantizer.codes_of(model.action_encoder(z, actions[t][None])).item() == codes[t].item()


def test_each_frame_goes_through_the_cnn_once() -> None:
    spec = NetworkSpec(
        latent_dim=16, depth=1, heads=2, num_codes=4, code_dim=8, decoder_hidden=32, encoders={"rgb": "drq"}
    )
    model = PriseModel({"rgb": (16, 16, 3)}, action_dim=2, task_emb_dim=0, history=4, spec=spec)
    seen: list[int] = []
    model.obs_encoder.encoders["rgb"].register_forward_hook(
        lambda m, args, out: seen.append(args[0].shape[0])
    )
    b, future = 3, 2
    batch = {
        "obs": {"rgb": torch.randint(0, 256, (b, 4 + future, 16, 16, 3), dtype=torch.uint8)},
        "actions": torch.rand(b, future + 1, 2),
        "valid": torch.ones(b, future + 1, dtype=torch.bool),
    }
    model.pretrain_losses(batch)
    assert seen == [b * (4 + future)]  # one call, T+K frames per window, not T per dynamics step
