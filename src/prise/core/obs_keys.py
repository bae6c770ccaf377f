"""Which observation keys a model sees: model key -> source keys, the same for files and envs.

A model key maps to one source key (renamed) or to several low-dim keys concatenated in order,
e.g. LIBERO's 9-d proprio ``{"proprio": ["gripper_states", "joint_states"]}``. A source may be a
derived key (`prise.core.derived_obs`), computed from a stored one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from prise.core.derived_obs import source_value

ObsKeys = Mapping[str, "str | Sequence[str]"]


def normalize_obs_keys(obs_keys: ObsKeys) -> dict[str, list[str]]:
    """``{model key: [source keys]}`` from the config's short form (a string or a list)."""
    return {name: [src] if isinstance(src, str) else list(src) for name, src in obs_keys.items()}


def select_obs(obs: Mapping[str, np.ndarray], obs_keys: Mapping[str, Sequence[str]]) -> dict[str, np.ndarray]:
    """One step's model observations from an environment's (model key -> source keys)."""
    out = {}
    for name, sources in obs_keys.items():
        if len(sources) == 1:
            out[name] = source_value(obs, sources[0])
        else:
            out[name] = np.concatenate(
                [np.asarray(source_value(obs, s), dtype=np.float32).reshape(-1) for s in sources]
            )
    return out
