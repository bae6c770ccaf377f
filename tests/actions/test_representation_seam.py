"""The action-representation seam: a second representation (test-only per-dimension bins,
tests/actions/bins.py) is fitted on the pretraining demos, trains, rolls out and reloads through the
same SkillPolicy, RolloutEvaluation and checkpoint code as PRISE's, with no change to them."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import lightning.pytorch as pl
import numpy as np
import pytest
import torch
from lightning.pytorch.loggers import CSVLogger

from prise.actions.registry import UnknownRepresentationError
from prise.policies.loading import load_policy
from prise.policies.prise.skill_policy import SkillPolicy
from prise.training.callbacks.rollout_evaluation import RolloutEvaluation
from tests.actions.bins import CLASS_PATH, BinsRepresentation, codes_of
from tests.builders import FEWSHOT_TASK as TASK
from tests.builders import quiet_trainer, stage1_checkpoint, state_datamodule
from tests.conftest import PRETRAIN_TASKS


def _pretraining_actions(data: Path) -> np.ndarray:
    out = []
    for task in PRETRAIN_TASKS:
        with h5py.File(data / f"{task}_demo.hdf5") as f:
            out += [f["data"][d]["actions"][()] for d in f["data"]]
    return np.concatenate(out)


def test_a_second_representation_trains_rolls_out_and_reloads(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pl.seed_everything(0)
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", representation=CLASS_PATH, lr=1e-2)
    assert isinstance(policy.actions, BinsRepresentation) and policy.method_name == "bins"
    assert len(policy.tokenizer) == 2**4  # MetaWorld's 4-d actions, 2 bins each
    # fitted on the stage-I checkpoint's pretraining demos (all four tasks), not on the few-shot ones
    actions = _pretraining_actions(pretrain_data)
    low, high = np.quantile(actions, 0.01, axis=0), np.quantile(actions, 0.99, axis=0)
    assert np.allclose(policy.actions.low.numpy(), low, atol=1e-5)
    assert np.allclose(policy.actions.high.numpy(), high, atol=1e-5)

    dm = state_datamodule(pretrain_data)  # 5 demos of reach-v3, as the skill policy's own tests
    head_before = policy.head.net[0].weight.detach().clone()
    evaluation = RolloutEvaluation(episodes_per_task=1, every_n_epochs=1, num_envs=1, workers=0, max_steps=30)
    trainer = quiet_trainer(
        tmp_path, max_epochs=2, logger=CSVLogger(tmp_path, name="bins"), callbacks=[evaluation]
    )
    trainer.fit(policy, datamodule=dm)

    # every step's target is its action's bin code, computed here independently
    ep = dm.episodes("train")[1]
    batch = {
        "task_id": torch.zeros(len(ep["actions"]), dtype=torch.long),
        "episode": torch.full((len(ep["actions"]),), ep["episode"]),
        "step": torch.arange(len(ep["actions"])),
    }
    expected = codes_of(ep["actions"].numpy(), low, high, 2)
    assert policy.target_tokens(batch).tolist() == expected.tolist()
    assert not torch.equal(policy.head.net[0].weight, head_before)  # pi learned, through Eq. 6 too

    results = json.loads((Path(trainer.log_dir) / "eval" / "results.json").read_text())
    assert (
        results["method"] == "bins" and len([e for e in results["evaluations"] if e["source"] == "fit"]) == 2
    )
    assert results["evaluations"][-1]["tasks"][TASK]["episodes"] == 1

    # the checkpoint rebuilds it from its saved state: no second fit, the same actions
    monkeypatch.setattr(BinsRepresentation, "fit", lambda self, episodes: pytest.fail("fitted again"))
    loaded, _ = load_policy(trainer.checkpoint_callback.best_model_path)
    assert isinstance(loaded.actions, BinsRepresentation) and loaded.method_name == "bins"
    z, codes = torch.randn(5, policy.encoder.latent_dim), torch.arange(5)
    assert torch.equal(loaded.decode(z, codes), policy.eval().decode(z, codes))
    assert torch.equal(loaded.head.net[0].weight, policy.head.net[0].weight)


def test_an_unknown_representation_is_named(stage1_run) -> None:
    with pytest.raises(UnknownRepresentationError, match="representation 'fast': not one of \\['prise'\\]"):
        SkillPolicy(stage1_checkpoint(stage1_run), representation="fast")
    with pytest.raises(UnknownRepresentationError, match="prise.data.datamodule.DemoDataModule"):
        SkillPolicy(stage1_checkpoint(stage1_run), representation="prise.data.datamodule.DemoDataModule")


def test_a_stage_three_checkpoint_of_the_earlier_layout_loads(stage1_run, tmp_path: Path) -> None:
    """Before the seam, SkillPolicy kept the whole stage-I network as `prise` (dynamics heads too)."""
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    trainer = quiet_trainer()
    trainer.strategy.connect(policy)
    trainer.save_checkpoint(new := tmp_path / "new.ckpt")
    checkpoint = torch.load(new, weights_only=True)
    old_names = {"encoder.": "prise.", "actions.": "prise."}
    state = {}
    for key, value in checkpoint["state_dict"].items():
        prefix = next((p for p in old_names if key.startswith(p)), None)
        state[old_names[prefix] + key.removeprefix(prefix) if prefix else key] = value
    state["prise.dynamics.net.0.weight"] = torch.zeros(2, 2)  # no longer kept: dropped on load
    checkpoint["state_dict"] = state
    assert any(k.startswith("prise.decoder.") for k in state)
    torch.save(checkpoint, old := tmp_path / "old.ckpt")
    loaded, _ = load_policy(old)
    z, codes = torch.randn(3, policy.encoder.latent_dim), torch.tensor([0, 1, 2])
    assert torch.equal(loaded.decode(z, codes), policy.decode(z, codes))
    obs = {"state": torch.randn(3, 4, 39)}
    emb = torch.randn(3, 384)
    tokens = policy.step_tokens(obs, emb)
    assert torch.equal(loaded.step_tokens(obs, emb), tokens)
    assert torch.equal(
        loaded.pick_tokens(loaded.latent_from_tokens(tokens)),
        policy.pick_tokens(policy.latent_from_tokens(tokens)),
    )
