"""`prise diagnose`: the measures on demos and rollouts, and the files it writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from prise.actions.episode_codes import encode_episodes
from prise.cli.diagnose import main as diagnose_main
from prise.data.datamodule import DemoDataModule
from prise.eval.rollouts import TaskEnvs, evaluate
from prise.policies.prise.diagnosis import (
    RolloutTokens,
    TokenRecorder,
    beyond_horizon_share,
    diagnose_demos,
    is_prefix,
    length_histogram,
    played_segments,
)
from prise.policies.prise.skill_policy import SkillPolicy
from tests.builders import FEWSHOT_TASK as TASK
from tests.builders import QUICK_ROLLOUTS, quiet_trainer, stage1_checkpoint, state_datamodule


def _dm(data: Path) -> DemoDataModule:
    return state_datamodule(data, max_demos_per_task=3)


def test_token_play_arithmetic() -> None:
    lengths = np.array([1, 1, 4, 2])  # tokens 0, 1: single codes; 2: four codes; 3: two
    # picks at t = 0 (4 codes: t = 0..3), t = 4 (1 code), t = 5 (2 codes, cut at the end: 1)
    assert played_segments(np.array([2, 0, 0, 0, 1, 3]), lengths) == [4, 1, 1]
    assert beyond_horizon_share([4, 1, 2], horizon=3) == pytest.approx(1 / 7)
    assert beyond_horizon_share([5, 5], horizon=1) == pytest.approx(8 / 10)
    assert is_prefix((3, 4), np.array([1, 3, 4, 0]), 1) and not is_prefix((3, 5), np.array([1, 3, 4, 0]), 1)
    assert is_prefix((0, 7, 7), np.array([1, 3, 4, 0]), 3)  # cut at the episode's end
    assert length_histogram([3, 1, 3, 2]) == {1: 1, 2: 1, 3: 2}


class _Oracle:
    """A policy whose pi always picks the relabeled target of the step (episodes in order)."""

    def __init__(self, policy: SkillPolicy, targets: list[np.ndarray]) -> None:
        self.policy, self.targets = policy, iter(targets)

    def __getattr__(self, name: str):
        return getattr(self.policy, name)

    def pick_tokens(self, z: torch.Tensor) -> torch.Tensor:
        target = next(self.targets)
        assert len(target) == len(z)
        return torch.as_tensor(target)


def test_an_oracle_pi_scores_perfectly_and_its_first_position_is_the_reconstruction(
    stage1_run, pretrain_data: Path
) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    episodes = _dm(pretrain_data).episodes("train")
    encoded = list(encode_episodes(policy.encoder, policy.actions, episodes, torch.device("cpu"), "codes"))
    targets = [policy.tokenizer.relabel(codes, "greedy") for _, codes, _ in encoded]
    d = diagnose_demos(_Oracle(policy, targets), episodes)

    steps = sum(len(t) for t in targets)
    assert d.episodes == len(episodes) == 3 and d.steps == steps
    assert d.relabel_accuracy == d.first_code_accuracy == d.prefix_consistency == 1.0
    assert d.pick_lengths == d.target_lengths and sum(d.target_lengths.values()) == steps
    lengths = policy.tokenizer.token_lengths
    assert max(d.target_lengths) > 1, "the test vocabulary should cover some steps with long tokens"
    assert d.single_code_share == pytest.approx(np.mean(np.concatenate([lengths[t] for t in targets]) == 1))
    # every step starts a token, so position 0 covers every step with the demo's own code
    assert d.decoder_count_by_position[0] == steps
    assert d.decoder_l1_by_position[0] == pytest.approx(d.reconstruction_l1, rel=1e-5)
    assert sum(d.played_lengths[n] * n for n in d.played_lengths) == steps


def test_a_real_pi_is_measured_consistently(stage1_run, pretrain_data: Path) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    d = diagnose_demos(policy, _dm(pretrain_data).episodes("train"))
    # an exact target is a prefix of the demo's codes; a prefix starts with the demo's code
    assert d.relabel_accuracy <= d.prefix_consistency <= d.first_code_accuracy <= 1.0
    counts = d.decoder_count_by_position
    assert counts[0] == d.steps and all(a >= b for a, b in zip(counts, counts[1:], strict=False))
    assert sum(counts) <= sum(n * c for n, c in d.pick_lengths.items())  # cut at episode ends


def test_the_recorder_gives_each_episode_the_tokens_it_played(stage1_run, pretrain_data: Path) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot").eval()
    recorder = TokenRecorder(policy)
    envs = TaskEnvs(0)
    try:  # 3 episodes on 2 environments: the first one plays episodes 0 and 2
        played = evaluate(
            recorder, _dm(pretrain_data).eval_tasks(), [0, 1, 2], 1000, envs, num_envs=2, max_steps=25
        )
    finally:
        envs.close()
    (picks,) = recorder.picks
    lengths = policy.tokenizer.token_lengths
    for episode, _, steps in played.episodes[TASK]:
        codes = sum(int(lengths[token]) for e, token in picks if e == episode)
        # each step plays one code of a token; a new token only when the last one is used up
        assert steps <= codes < steps + lengths.max(), episode
    assert {e for e, _ in picks} == {0, 1, 2}


def test_rollout_tokens_split_by_outcome() -> None:
    lengths = np.array([1, 1, 5])
    picks = [[(0, 2), (0, 0), (1, 0), (1, 1), (1, 0)], [(0, 2)]]  # two tasks
    outcomes = [[True, False], [False]]
    r = RolloutTokens.of(picks, outcomes, lengths, horizon=3)
    assert r.episodes == 3 and r.success_rate == pytest.approx(1 / 3) and r.picks == 6
    assert r.picked_lengths == {1: 4, 5: 2}
    assert r.mean_length_successes == 3.0 and r.mean_length_failures == pytest.approx(8 / 4)
    assert r.picks_per_episode_successes == 2.0 and r.picks_per_episode_failures == 2.0
    assert r.beyond_horizon_share == pytest.approx(4 / 14)


def test_cli_writes_beside_an_earlier_diagnosis(
    stage1_run, pretrain_data: Path, tmp_path: Path, capsys
) -> None:
    policy = SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot")
    dm = _dm(pretrain_data)
    trainer = quiet_trainer(max_steps=2, enable_checkpointing=False)
    trainer.fit(policy, datamodule=dm)
    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    trainer.save_checkpoint(ckpt)
    argv = ["--ckpt_path", str(ckpt), *QUICK_ROLLOUTS, "--max_steps", "20"]
    assert diagnose_main(argv) == 0
    first = tmp_path / "run" / "diagnosis"
    report = json.loads((first / "diagnosis.json").read_text())
    (row,) = report["runs"]
    assert row["method"] == "prise" and row["tasks"] == [TASK] and row["demos"]["episodes"] == 3
    assert row["rollouts"]["episodes"] == 2 and row["rollouts"]["picks"] > 0
    said = capsys.readouterr().out  # one line per evaluation: step, mean success, seconds
    assert "run step 2: rolling out 1 task(s) x 2 episode(s) ..." in said
    rate = 100 * row["rollouts"]["success_rate"]
    assert f"run step 2: mean success {rate:.1f}% over 1 task(s), " in said
    assert (first / "diagnosis.png").stat().st_size > 0
    assert "| run | relabel acc %" in (first / "diagnosis.md").read_text()
    before = (first / "diagnosis.json").read_bytes()

    assert diagnose_main([*argv[:2], "--episodes", "0"]) == 0  # a second diagnosis goes beside
    assert (first / "diagnosis.json").read_bytes() == before
    again = json.loads((tmp_path / "run" / "diagnosis-1" / "diagnosis.json").read_text())
    assert again["runs"][0]["rollouts"] is None
    assert again["runs"][0]["demos"] == row["demos"]  # demos are measured deterministically

    assert diagnose_main(["--ckpt_path", stage1_checkpoint(stage1_run), "--episodes", "0"]) == 1
    assert "PrisePretraining checkpoint" in capsys.readouterr().err
