"""The second fidelity pass: where the paper is silent, the defaults follow the authors' code
(FrankZheng2022/PRISE); each test fails on the behaviour before it. (pi's token set, the first item
of the pass, is tested with the skill policy: tests/policies/test_skill_policy.py.)"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
import torch
import yaml

from prise.actions.prise.network import NetworkSpec, PriseModel
from prise.actions.prise.pretraining import PrisePretraining
from prise.data.datamodule import DemoDataModule
from prise.data.demo_reader import DemoReader
from prise.experiments.plan_builder import PlanBuilder
from prise.experiments.scales import SCALES
from prise.policies.act.policy import ActPolicy
from tests.builders import stage1_checkpoint, state_datamodule

ROOT = Path(__file__).parents[1]
CONFIGS = ROOT / "configs"


def _init_args(config: str) -> dict:
    return yaml.safe_load((CONFIGS / config).read_text())["model"]["init_args"]


def test_act_pretrained_keeps_the_stage1_encoder_frozen(stage1_run, pretrain_data: Path) -> None:
    spec = state_datamodule(pretrain_data).data_spec
    small = {"chunk_size": 3, "hidden_dim": 32, "encoder_layers": 1, "heads": 2}
    frozen = ActPolicy(stage1_checkpoint(stage1_run), data_spec=spec, **small)
    encoder = [*frozen.obs_encoder.parameters(), *frozen.transformer.parameters()]
    assert encoder and not any(p.requires_grad for p in encoder)
    assert all(p.requires_grad for p in frozen.act_net.parameters())
    assert frozen.method_name == "act_pretrained"
    tuned = ActPolicy(stage1_checkpoint(stage1_run), freeze_encoder=False, data_spec=spec, **small)
    assert all(p.requires_grad for p in tuned.obs_encoder.parameters())
    assert tuned.method_name == "act_pretrained_finetuned"  # never reported as the paper's row


def test_act_uses_the_papers_k_where_the_paper_sets_it() -> None:
    for config in ("metaworld/act.yaml", "libero/libero10_act.yaml", "libero/libero90_act.yaml"):
        assert _init_args(config)["chunk_size"] == 8, config
        assert yaml.safe_load((CONFIGS / config).read_text())["data.init_args.future"] == 7, config
    # the CPU k is the one chosen on pretraining tasks' validation data, as archived
    chosen = re.search(
        r"Chosen: \*\*act_chunk = (\d+)\*\*", (ROOT / "results/cpu/choices/act_chunk.md").read_text()
    )
    assert chosen and _init_args("metaworld/act_state.yaml")["chunk_size"] == int(chosen[1])


def test_shift_augmentation_pads_as_the_authors() -> None:
    def pad(config: str) -> int:
        return yaml.safe_load((CONFIGS / config).read_text())["data"]["init_args"]["shift_pad"]

    assert pad("metaworld/data_pixels.yaml") == 2  # MetaWorld +-2 px (was 4)
    assert pad("libero/data.yaml") == 4  # TranslationAug(translation=8): 8 // 2 (was 6)
    assert DemoDataModule(tasks=["reach-v3"]).augmentation.pad == 2


def test_each_seed_few_shots_on_its_own_demos(state_data: Path) -> None:
    path = next(state_data.glob("reach-v3*.hdf5"))  # 3 demos: keep 2
    first = DemoReader(path, {"state": "state"}, max_demos=2).demos
    assert first == ["demo_0", "demo_1"]
    picks = {
        seed: DemoReader(path, {"state": "state"}, max_demos=2, demo_seed=seed).demos for seed in range(6)
    }
    assert all(len(d) == 2 and d == sorted(d, key=lambda k: int(k.split("_")[1])) for d in picks.values())
    assert len({tuple(d) for d in picks.values()}) > 1  # seeds differ
    assert DemoReader(path, {"state": "state"}, max_demos=2, demo_seed=3).demos == picks[3]  # and repeat
    # the CPU study generates a pool of 25 per held-out task and passes each run's seed
    jobs = PlanBuilder(SCALES["cpu"], [2], cwd=CONFIGS.parent).study()
    demos = next(j for j in jobs if j.id == "demos/fewshot")
    assert demos.args[demos.args.index("--demos") + 1] == "25"
    runs = [j for j in jobs if j.id.startswith("fewshot/")]
    assert runs and all(
        {"--data.init_args.max_demos_per_task=5", "--data.init_args.demo_seed=2"} <= set(j.args) for j in runs
    )


def _tiny_model() -> tuple[PriseModel, dict]:
    torch.manual_seed(0)
    spec = NetworkSpec(
        encoders={"state": "mlp"},
        latent_dim=16,
        depth=1,
        heads=2,
        dropout=0.0,
        num_codes=6,
        code_dim=8,
        decoder_hidden=32,
        restart_dead_codes=False,
    )
    model = PriseModel({"state": (5,)}, action_dim=4, task_emb_dim=0, history=2, spec=spec)
    k = 3
    batch = {
        "obs": {"state": torch.randn(6, 2 + k, 5)},
        "actions": torch.rand(6, k + 1, 4) * 2 - 1,
        "valid": torch.ones(6, k + 1, dtype=torch.bool),
    }
    return model, batch


def test_the_authors_stage1_loss_form() -> None:
    model, batch = _tiny_model()
    model.eval()  # no dropout, no code restarts: both forms see the same network
    ours = model.pretrain_losses(batch, form="mean")
    theirs = model.pretrain_losses(batch, form="authors")
    k = batch["actions"].shape[1] - 1
    # 2 - 2cos summed over K steps; ours: -cos averaged over them
    assert float(theirs["loss_dyn"]) == pytest.approx(2 * k * (1 + float(ours["loss_dyn"])), rel=1e-5)
    z = model.window_latents(batch["obs"], None)
    e, _, _ = model.quantizer(model.action_encoder(z, batch["actions"]), batch["valid"])
    per_step = model.decoder.loss(z, e, batch["actions"])  # L1 summed over the 4 dims, (B, K+1)
    assert float(ours["loss_act_decode"]) == pytest.approx(float(per_step.mean()), rel=1e-5)
    assert float(theirs["loss_act_decode"]) == pytest.approx(
        float(per_step[:, :k].mean(0).sum() / 4), rel=1e-5
    )
    assert float(theirs["loss_vq"]) == pytest.approx(k * float(ours["loss_vq"]), rel=1e-5)
    assert inspect.signature(PrisePretraining).parameters["loss_form"].default == "authors"
