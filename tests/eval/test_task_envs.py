"""`TaskEnvs` builds a run's pool once: evaluations with and without a video share it."""

from __future__ import annotations

from prise.core.eval_task import EvalTask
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
