"""Selection that does not peek: the training's evaluations play validation episodes and pick a
checkpoint; the picked and the final weights are scored on test episodes of another seed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

import prise.training.callbacks.rollout_evaluation as rollout_evaluation
from prise.core.config_error import ConfigError
from prise.eval.provenance import cpu_id
from prise.eval.stage1_identity import weights_hash
from prise.policies.prise.skill_policy import SkillPolicy
from prise.training.callbacks.rollout_evaluation import RolloutEvaluation
from prise.training.callbacks.selected_checkpoint import SelectedCheckpoint
from tests.builders import quiet_trainer, stage1_checkpoint, state_datamodule


def _weights(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


class _Snapshots(pl.Callback):
    """The module's weights after each optimizer step."""

    def __init__(self) -> None:
        self.at: dict[int, dict[str, torch.Tensor]] = {}

    def on_train_batch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule, *args: Any) -> None:
        self.at[trainer.global_step] = _weights(pl_module)


def test_the_selected_and_final_weights_play_the_test_episodes(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    played: list[tuple[int, int, dict[str, torch.Tensor]]] = []  # (seed, episodes, weights)
    real = rollout_evaluation.evaluate

    def spy(policy: Any, tasks: Any, episodes: Any, seed: int, *args: Any, **kwargs: Any) -> Any:
        played.append((seed, len(episodes), _weights(policy)))
        return real(policy, tasks, episodes, seed, *args, **kwargs)

    monkeypatch.setattr(rollout_evaluation, "evaluate", spy)
    pl.seed_everything(0)
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    evaluation = RolloutEvaluation(
        episodes_per_task=2,
        test_episodes_per_task=3,
        every_n_steps=2,
        num_envs=1,
        workers=0,
        max_steps=4,
        video=False,
    )
    snapshots = _Snapshots()
    trainer = quiet_trainer(
        tmp_path, max_steps=6, callbacks=[snapshots, evaluation], enable_checkpointing=False
    )
    trainer.fit(policy, datamodule=state_datamodule(pretrain_data, batch_size=64))

    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    fit = [e for e in results["evaluations"] if e["source"] == "fit"]
    tests = {e["source"]: e for e in results["evaluations"] if e["source"].startswith("test_")}
    assert [e["step"] for e in fit] == [2, 4, 6]
    assert results["test_seed"] == 2000 and results["test_episodes_per_task"] == 3
    # 4-step episodes all fail, so every evaluation ties and the earliest is picked
    assert evaluation.selected.step == 2 and tests["test_selected"]["step"] == 2
    assert tests["test_final"]["step"] == 6
    assert all(t["episodes"] == 3 for e in tests.values() for t in e["tasks"].values())
    # validation evaluations on seed 1000 with 2 episodes; then the final and the picked weights on 2000
    assert [(seed, n) for seed, n, _ in played] == [(1000, 2)] * 3 + [(2000, 3)] * 2
    assert _same(played[3][2], snapshots.at[6]) and _same(played[4][2], snapshots.at[2])
    assert not _same(snapshots.at[2], snapshots.at[6])
    assert _same(_weights(policy), snapshots.at[6])  # the final weights are put back
    provenance = results["provenance"]
    assert provenance["evaluation"]["test_seed"] == 2000 and provenance["evaluation"]["seed"] == 1000
    demo = next(pretrain_data.glob("reach-v3*.hdf5"))
    assert provenance["data"] == {demo.name: "sha256:" + hashlib.sha256(demo.read_bytes()).hexdigest()}
    ckpt = Path(stage1_checkpoint(stage1_run)).read_bytes()
    assert provenance["stage1_checkpoint"] == "sha256:" + hashlib.sha256(ckpt).hexdigest()
    stage1 = torch.load(stage1_checkpoint(stage1_run), map_location="cpu", weights_only=False)
    assert provenance["stage1_weights"] == weights_hash(stage1["state_dict"], stage1["skill_vocabulary"])
    assert provenance["versions"]["torch"] == torch.__version__
    # the CPU generation, which a VM's model name ("AMD EPYC") hides
    assert provenance["machine"]["cpu_id"] == cpu_id()
    assert "cpu family" in cpu_id() or not Path("/proc/cpuinfo").exists()


class _KilledAtTheEnd(pl.Callback):
    """Stops the process's fit where a session's end can: after the last checkpoint, before the
    test episodes (its on_train_end runs before RolloutEvaluation's)."""

    def on_train_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        raise RuntimeError("killed")


def test_a_run_killed_after_its_last_checkpoint_plays_its_test_episodes_when_resumed(
    stage1_run, pretrain_data: Path, tmp_path: Path
) -> None:
    # Lightning skips the training loop of a run resumed at max_steps, on_train_end included, so
    # such a run never finished (a study's job failed on it, 2026-12-25)
    def fit(*first: pl.Callback, ckpt_path: str | None = None) -> RolloutEvaluation:
        pl.seed_everything(0)
        evaluation = RolloutEvaluation(
            episodes_per_task=2, test_episodes_per_task=3, every_n_steps=2, num_envs=1, workers=0,
            max_steps=4, video=False,
        )  # fmt: skip
        every = ModelCheckpoint(
            tmp_path / "checkpoints", every_n_train_steps=2, save_top_k=-1, save_last=True
        )
        trainer = quiet_trainer(tmp_path, max_steps=6, callbacks=[*first, evaluation, every])
        policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
        trainer.fit(policy, datamodule=state_datamodule(pretrain_data, batch_size=64), ckpt_path=ckpt_path)
        return evaluation

    with pytest.raises(RuntimeError, match="killed"):
        fit(_KilledAtTheEnd())
    killed = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert not killed["finished"] and [e["step"] for e in killed["evaluations"]] == [2, 4, 6]

    fit(ckpt_path=str(tmp_path / "checkpoints" / "last.ckpt"))
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert results["finished"] and results["test_seed"] == 2000 and results["test_episodes_per_task"] == 3
    fit_steps = [e["step"] for e in results["evaluations"] if e["source"] == "fit"]
    tests = {e["source"]: e["step"] for e in results["evaluations"] if e["source"].startswith("test_")}
    assert fit_steps == [2, 4, 6]  # no training and no evaluation again: only the end
    assert tests == {"test_final": 6, "test_selected": 2}


def test_the_pick_is_the_earliest_best_and_a_copy() -> None:
    module = torch.nn.Linear(2, 1)
    chosen = SelectedCheckpoint()
    assert chosen.offer(module, 0, 10, 0.5)
    kept = _weights(module)
    with torch.no_grad():
        module.weight.add_(1.0)
    assert not chosen.offer(module, 1, 20, 0.5)  # a tie keeps the earlier
    assert chosen.step == 10 and _same(chosen.weights or {}, kept)
    assert chosen.offer(module, 2, 30, 0.6) and chosen.step == 30
    restored = SelectedCheckpoint()
    restored.load_state_dict(chosen.state_dict())  # a resumed run picks as an unbroken one
    assert (
        restored.step == 30
        and restored.mean_success == 0.6
        and _same(restored.weights or {}, _weights(module))
    )


def test_test_episodes_of_the_validation_seed_are_refused() -> None:
    with pytest.raises(ConfigError, match="test_seed=7 equals seed"):
        RolloutEvaluation(seed=7, test_seed=7)
    RolloutEvaluation(seed=7, test_seed=7, test_episodes_per_task=0)  # no test scoring: nothing to clash
