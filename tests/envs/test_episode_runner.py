"""`run_episodes` over an `EnvPool`: every episode played once, in order, with resets in the workers."""

from __future__ import annotations

import functools
import io
import os
import signal
from collections.abc import Mapping, Sequence

import numpy as np
import pytest
from rich.console import Console

from prise.envs.env_pool import EnvPool, WorkerDied
from prise.envs.episode_runner import Episode, play_all, run_episodes
from prise.eval.rollout_progress import RolloutProgress


class CountdownEnv:
    """Succeeds after ``goal`` steps; its observation is (steps since reset, goal)."""

    max_path_length = 500

    def __init__(self) -> None:
        self.t, self.goal = 0, 0

    def reset(self, goal: int) -> dict[str, np.ndarray]:
        self.t, self.goal = 0, goal
        return self._obs()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, dict]:
        assert action.shape == (1,)
        self.t += 1
        return self._obs(), 0.0, self.t >= self.goal, {}

    def _obs(self) -> dict[str, np.ndarray]:
        return {"state": np.array([self.t, self.goal], dtype=np.float32)}

    def render(self) -> np.ndarray:
        return np.full((2, 2, 3), self.t, dtype=np.uint8)

    def close(self) -> None:
        pass


class CheckingAgent:
    """Asserts that each environment's observations count up from 0 between its restarts."""

    def reset(self, n: int) -> None:
        self.seen = [0] * n

    def restart(self, idx: Sequence[int]) -> None:
        for i in idx:
            self.seen[i] = 0

    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        assert idx is not None
        for j, i in enumerate(idx):
            assert obs["state"][j, 0] == self.seen[i], "observation of another episode"
            self.seen[i] += 1
        return np.zeros((len(idx), 1), dtype=np.float32)


GOALS = [3, 9, 1, 30, 4, 2, 7]
LIMIT = 8


def _play(workers: int, size: int, groups: int, record: bool = False) -> tuple[list, int]:
    pool = EnvPool(size, workers)
    try:
        pool.make([CountdownEnv] * size)
        plays = [Episode({"goal": g}, record=record and e == 0) for e, g in enumerate(GOALS)]
        return run_episodes(pool, CheckingAgent(), plays, LIMIT, groups=groups)
    finally:
        pool.close()


@pytest.mark.parametrize(("workers", "size", "groups"), [(0, 3, 1), (0, 3, 2), (2, 3, 2), (1, 7, 2)])
def test_every_episode_is_played_once_with_its_outcome(workers: int, size: int, groups: int) -> None:
    results, total = _play(workers, size, groups)
    assert [r.success for r in results] == [g <= LIMIT for g in GOALS]
    assert [r.length for r in results] == [min(g, LIMIT) for g in GOALS]
    assert total == sum(min(g, LIMIT) for g in GOALS)


def test_a_recorded_episode_has_its_first_frame_and_one_per_step() -> None:
    results, _ = _play(workers=1, size=2, groups=2, record=True)
    frames = results[0].frames
    assert [int(f[0, 0, 0]) for f in frames] == list(range(GOALS[0] + 1))
    assert all(not r.frames for r in results[1:])


def test_only_first_round_episodes_can_be_recorded() -> None:
    pool = EnvPool(1, 0)
    pool.make([CountdownEnv])
    with pytest.raises(ValueError, match="episode 1 cannot be recorded"):
        run_episodes(pool, CheckingAgent(), [Episode({"goal": 1}), Episode({"goal": 1}, record=True)], 5)


def _metaworld(task: str, seed: int):
    from prise.envs.metaworld import MetaWorldEnv

    return MetaWorldEnv(task, seed=seed)


class ExpertAgent:
    """MetaWorld's scripted policy, one per environment (it only needs the 39-d state)."""

    def __init__(self, task: str) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        self.expert = ENV_POLICY_MAP[task]()

    def reset(self, n: int) -> None: ...
    def restart(self, idx: Sequence[int]) -> None: ...

    def act(self, obs: Mapping[str, np.ndarray], idx: Sequence[int] | None = None) -> np.ndarray:
        return np.stack([self.expert.get_action(s) for s in obs["state"]]).astype(np.float32)


def test_metaworld_expert_succeeds_the_same_in_workers_and_in_process() -> None:
    task, outcomes = "reach-v3", []
    plays = [Episode({"variation": v, "seed": v}) for v in range(3)]
    for workers in (0, 1):
        pool = EnvPool(2, workers)
        try:
            pool.make([functools.partial(_metaworld, task, 7)] * 2)
            results, _ = run_episodes(pool, ExpertAgent(task), plays, 150)
        finally:
            pool.close()
        outcomes.append([(r.success, r.length) for r in results])
    assert outcomes[0] == outcomes[1] and all(ok for ok, _ in outcomes[0])


class DyingEnv(CountdownEnv):
    """A `CountdownEnv` whose process is killed (SIGKILL, as a MuJoCo/EGL crash) at its ``at``-th
    step, once: the marker file says it already happened."""

    def __init__(self, marker: str, at: int) -> None:
        super().__init__()
        self.marker, self.at, self.steps = marker, at, 0

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, dict]:
        self.steps += 1
        if self.steps == self.at and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
        return super().step(action)


def test_a_worker_killed_mid_evaluation_is_restarted_and_its_episodes_replayed(tmp_path) -> None:
    marker = tmp_path / "died"
    pool = EnvPool(4, 2)
    messages: list[str] = []
    try:
        # env 1 lives in worker 1; it dies in the middle of its first episode
        pool.make([CountdownEnv, functools.partial(DyingEnv, str(marker), 2), CountdownEnv, CountdownEnv])
        pid = pool.procs[1].pid
        plays = [Episode({"goal": g}) for g in GOALS]
        screen = io.StringIO()
        bar = RolloutProgress(
            "eval step 7", len(GOALS), 1, console=Console(file=screen, force_terminal=True, color_system=None)
        )
        with bar:
            results, _ = play_all(pool, CheckingAgent(), plays, LIMIT, log=messages.append, on_episode=bar)
        assert marker.exists() and pool.procs[1].pid != pid  # it did die, and was spawned again
        # the live bar counted each episode once, the re-played ones included, and was drawn
        assert (bar.done, bar.successes) == (len(GOALS), sum(g <= LIMIT for g in GOALS))
        assert f"{len(GOALS)}/{len(GOALS)} episodes, {bar.successes} succeeded" in screen.getvalue()
        assert [r.success for r in results] == [g <= LIMIT for g in GOALS]
        assert [r.length for r in results] == [min(g, LIMIT) for g in GOALS]
        assert len(messages) == 1 and "env worker 1 died (exit code -9)" in messages[0]
        assert "re-playing" in messages[0]
        again, _ = run_episodes(pool, CheckingAgent(), plays, LIMIT)  # the pool works on as before
        assert [r.length for r in again] == [r.length for r in results]
    finally:
        pool.close()


def test_a_worker_that_keeps_dying_fails_the_evaluation(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    import prise.envs.episode_runner as runner

    monkeypatch.setattr(runner, "MAX_RESTARTS", 0)
    pool = EnvPool(2, 2)
    try:
        pool.make([CountdownEnv, functools.partial(DyingEnv, str(tmp_path / "died"), 1)])
        with pytest.raises(WorkerDied, match="env worker 1 died"):
            play_all(pool, CheckingAgent(), [Episode({"goal": 5})] * 4, LIMIT, log=lambda m: None)
    finally:
        pool.close()
