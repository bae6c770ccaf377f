"""Observation keys computed from stored ones, the same way for demo files and environments.

A derived key is named in ``obs_keys`` like a stored one (``{"state": "state_goal_hidden"}``):
the demo reader computes it from the file's base key as it reads, and a rollout computes it from
the environment's, so the data and the env cannot disagree and no demo file has to be rewritten.

- ``state_goal_hidden``: MetaWorld's 39-d state with the goal position (its last 3 values)
  zeroed, as MetaWorld does when an env is partially observable (`SawyerXYZEnv._get_obs`; the
  ML1/ML10/ML45 benchmarks' setting). The CPU study's state otherwise tells the policy where the
  goal is, which the paper's pixels show only where the goal is a visible object (issue 32).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

METAWORLD_GOAL = slice(36, 39)  # `np.hstack((curr_obs, prev_obs, pos_goal))`: 18 + 18 + 3


def _goal_zeroed(state: np.ndarray) -> np.ndarray:
    if state.shape[-1] != 39:
        raise ValueError(f"state_goal_hidden needs MetaWorld's 39-d state; got width {state.shape[-1]}")
    out = np.array(state, dtype=np.float32, copy=True)
    out[..., METAWORLD_GOAL] = 0.0
    return out


@dataclass(frozen=True)
class DerivedKey:
    """An observation computed from one stored low-dim key.

    Attributes:
        base: the stored key it is computed from (in the file's ``obs/`` and the env's dict).
        compute: ``(..., width) -> (..., width')`` on one step or a whole episode.
    """

    base: str
    compute: Callable[[np.ndarray], np.ndarray]


DERIVED_KEYS: dict[str, DerivedKey] = {
    "state_goal_hidden": DerivedKey("state", _goal_zeroed),
}


def stored_key(source: str) -> str:
    """The key to read for ``source``: its base if derived, else itself."""
    derived = DERIVED_KEYS.get(source)
    return derived.base if derived else source


def source_value(obs: dict[str, np.ndarray], source: str) -> np.ndarray:
    """``obs[source]``, computing a derived key from its base when ``obs`` does not hold it."""
    if source in obs or source not in DERIVED_KEYS:
        return obs[source]
    derived = DERIVED_KEYS[source]
    return derived.compute(np.asarray(obs[derived.base]))
