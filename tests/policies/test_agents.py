"""`SkillAgent.act` plays a token's codes in order, then asks pi again."""

from __future__ import annotations

import numpy as np
import torch

from prise.actions.skill_tokenizer import SkillTokenizer
from prise.policies.latent_agent import TokenHistory
from prise.policies.prise.agent import SkillAgent


class ScriptedPolicy:
    """pi always picks the next token of a script; psi returns the code (and the newest state) as
    the action."""

    def __init__(self, tokenizer: SkillTokenizer, script: list[int]) -> None:
        self.tokenizer, self.script, self.calls = tokenizer, list(script), 0
        self.latents: list[torch.Tensor] = []

    def step_tokens(self, obs, task_emb):
        return obs["state"].float()[:, :, None]  # (N, 1, M=1, D=1): the observation is its token

    def latent_from_tokens(self, tokens):
        return tokens[:, -1, 0]  # the current observation

    def pick_tokens(self, z):
        self.calls += 1
        return torch.tensor([self.script.pop(0) for _ in range(z.shape[0])])

    def decode(self, z, codes):
        return torch.stack([codes.float(), z[:, 0]], dim=1)


def test_act_plays_codes_in_order_then_queries_pi_again() -> None:
    tok = SkillTokenizer(4, [(0,), (1,), (2,), (3,), (3, 1, 2), (0, 0)])
    policy = ScriptedPolicy(tok, [4, 5, 1])
    agent = SkillAgent(policy, task_emb=None, history=2)
    agent.reset(1)
    played, seen_obs = [], []
    for t in range(6):
        action = agent.act({"state": np.array([[float(t)]])})
        played.append(int(action[0, 0]))
        seen_obs.append(float(action[0, 1]))
    assert played == [3, 1, 2, 0, 0, 1]  # token 4 = (3, 1, 2), then token 5 = (0, 0), then token 1
    assert policy.calls == 3
    assert seen_obs == [0, 1, 2, 3, 4, 5]  # each code is decoded on the current observation


def test_open_loop_cap_and_batched_envs() -> None:
    tok = SkillTokenizer(4, [(0,), (1,), (2,), (3,), (3, 1, 2)])
    policy = ScriptedPolicy(tok, [4, 4, 4, 4, 4, 4])
    agent = SkillAgent(policy, task_emb=None, history=3, max_open_loop=2)
    agent.reset(2)
    out = [agent.act({"state": np.zeros((2, 1))})[:, 0].tolist() for _ in range(4)]
    assert out == [[3, 3], [1, 1], [3, 3], [1, 1]] and policy.calls == 2  # both envs asked together


def test_history_is_start_padded_like_training_windows() -> None:
    h = TokenHistory(history=3)
    step = lambda a, b: torch.tensor([[a], [b]], dtype=torch.float32)[:, :, None, None]  # noqa: E731
    assert h.push(step(1, 5))[:, :, 0, 0].tolist() == [[1, 1, 1], [5, 5, 5]]
    h.push(step(2, 6))
    assert h.push(step(3, 7))[:, :, 0, 0].tolist() == [[1, 2, 3], [5, 6, 7]]


def test_history_rows_restart_and_step_independently() -> None:
    """An environment that starts a new episode is padded afresh; the others keep their past."""
    h = TokenHistory(history=3)
    one = lambda *v: torch.tensor(v, dtype=torch.float32)[:, None, None, None]  # noqa: E731
    h.reset(3)
    h.push(one(1, 5, 8))
    h.push(one(2, 6), idx=[0, 1])  # env 2 is in flight elsewhere this step
    h.restart([1])
    assert h.push(one(9, 3), idx=[1, 2])[:, :, 0, 0].tolist() == [[9, 9, 9], [8, 8, 3]]
    assert h.push(one(4), idx=[0])[:, :, 0, 0].tolist() == [[1, 2, 4]]


def test_agent_restart_clears_the_pending_codes() -> None:
    tok = SkillTokenizer(4, [(0,), (1,), (2,), (3,), (3, 1, 2)])
    policy = ScriptedPolicy(tok, [4, 0])
    agent = SkillAgent(policy, task_emb=None, history=2)
    agent.reset(1)
    assert agent.act({"state": np.zeros((1, 1))})[0, 0] == 3  # token 4 = (3, 1, 2) starts
    agent.restart([0])  # the episode ended: (1, 2) must not leak into the next one
    assert agent.act({"state": np.zeros((1, 1))})[0, 0] == 0 and policy.calls == 2


def test_token_history_gives_the_training_latent(stage1_run) -> None:
    """Encoding step by step equals encoding the start-padded window at once, as in training."""

    from prise.policies.latent_agent import _latent
    from prise.policies.prise.skill_policy import SkillPolicy
    from tests.builders import stage1_checkpoint

    policy = SkillPolicy(stage1_checkpoint(stage1_run)).eval()
    states, emb = torch.randn(6, 39), torch.randn(384)
    history = TokenHistory(4)
    for t in range(6):
        z = _latent(policy, history, {"state": states[t][None].numpy()}, [0], emb, torch.device("cpu"))
    idx = torch.tensor([2, 3, 4, 5])
    expected = policy.encoder.transformer.latest(
        policy.encoder.obs_encoder({"state": states[idx][None]}, emb[None])
    )
    assert torch.allclose(z, expected, atol=1e-5)
