"""`TaskEnvs` builds a run's pool once: evaluations with and without a video share it."""

from __future__ import annotations

import numpy as np

from prise.core.eval_task import EvalTask
from prise.core.seeding import episode_reset
from prise.envs.episode_runner import Episode, play_all
from prise.eval.rollouts import TaskEnvs

TASK = EvalTask("reach-v3", {"type": "metaworld", "env_name": "reach-v3"}, {"state": ["state"]})


def test_a_renderable_pool_serves_unrecorded_evaluations_too() -> None:
    envs = TaskEnvs(0)
    try:
        pool, _ = envs.get(TASK, 2, 0, record=False)
        plain = list(pool.envs)
        envs.get(TASK, 2, 0, record=True)  # a video needs a renderable env 0: built anew
        recording = list(pool.envs)
        assert recording[0] is not plain[0]
        envs.get(TASK, 2, 0, record=False)  # and it serves the next, unrecorded evaluation as is
        assert list(pool.envs) == recording
        envs.get(TASK, 2, 0, record=2)  # two episodes on video: both environments render
        assert all(p is not r for p, r in zip(pool.envs, recording, strict=True))
    finally:
        envs.close()


def test_a_renderable_run_builds_its_pool_once() -> None:
    envs = TaskEnvs(0, renderable=True)
    try:
        pool, _ = envs.get(TASK, 2, 0, record=False)
        first = list(pool.envs)
        for record in (True, False, True):
            envs.get(TASK, 2, 0, record=record)
            assert list(pool.envs) == first
    finally:
        envs.close()


class _ObsAgent:
    """Actions from the observation (so any difference in the physics shows), keeping every
    observation it was shown."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def reset(self, n: int) -> None: ...
    def restart(self, idx: list[int]) -> None: ...

    def act(self, obs: dict[str, np.ndarray], idx: list[int] | None = None) -> np.ndarray:
        self.seen.append(obs["state"].copy())
        return np.tanh(3.0 * obs["state"][:, :4] - 1.0).astype(np.float32)


def _play(envs: TaskEnvs, record: bool) -> tuple[list[tuple[bool, int]], np.ndarray]:
    pool, _ = envs.get(TASK, 2, 0, record=record)
    plays = [Episode(episode_reset(0, TASK.name, ep), record=record and ep == 0) for ep in range(3)]
    agent = _ObsAgent()
    results, _ = play_all(pool, agent, plays, 40)
    return [(r.success, r.length) for r in results], np.concatenate(agent.seen)


def test_a_reused_renderable_pool_plays_the_episodes_a_fresh_one_does() -> None:
    fresh, reused = TaskEnvs(0), TaskEnvs(0, renderable=True)
    try:
        _play(reused, record=True)  # an evaluation with a video first, on the pool that is reused
        (got, got_obs), (want, want_obs) = _play(reused, record=False), _play(fresh, record=False)
        assert got == want and len(got_obs) >= 3 * 40 // 2
        np.testing.assert_array_equal(got_obs, want_obs)
    finally:
        fresh.close()
        reused.close()
