"""Training windows around a step t, and the index arithmetic behind them.

A window for step ``t`` of an episode of length ``L`` holds

- observations for steps ``t-T+1 .. t+K`` (``T + K`` frames): the ``T``-step history that gives
  ``z_t``, and the ``K`` later steps whose own histories give ``z_{t+1} .. z_{t+K}`` for the
  dynamics rollout. Every distinct frame appears once, so an encoder runs on each frame once.
  Steps before the episode start repeat the first step; steps past the end repeat the last.
- actions for steps ``t .. t+K`` (``K + 1``): ``a_t`` and the next ``K`` actions;
- ``valid`` for steps ``t .. t+K``: False past the episode end (``valid[0]`` is always True).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WindowIndex:
    """Step indices of one window (see the module docstring)."""

    obs_steps: np.ndarray  # (T + K,) int64, clamped into [0, L)
    action_steps: np.ndarray  # (K + 1,) int64, clamped into [0, L)
    valid: np.ndarray  # (K + 1,) bool


def window_index(t: int, length: int, history: int, future: int) -> WindowIndex:
    """Indices of the window around step ``t`` of an episode of ``length`` steps.

    Args:
        t: the current step, ``0 <= t < length``.
        length: episode length ``L``.
        history: ``T``, steps of observation history behind each latent state (``T >= 1``).
        future: ``K``, dynamics steps rolled forward (``K >= 0``).
    """
    if not 0 <= t < length:
        raise IndexError(f"step {t} outside an episode of {length} steps")
    if history < 1 or future < 0:
        raise ValueError(f"history must be >= 1 and future >= 0, got history={history}, future={future}")
    raw_obs = np.arange(t - history + 1, t + future + 1)
    raw_act = np.arange(t, t + future + 1)
    return WindowIndex(
        obs_steps=np.clip(raw_obs, 0, length - 1),
        action_steps=np.clip(raw_act, 0, length - 1),
        valid=raw_act < length,
    )
