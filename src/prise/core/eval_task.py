"""`EvalTask`: everything needed to roll a policy out on one task, without its demo file."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class EvalTask:
    """One task a policy is evaluated on (saved in its checkpoints).

    Args:
        name: the task name (the demo file's stem).
        env_args: the demo file's ``env_args`` (how to rebuild its environment).
        obs_keys: model key -> environment keys, as the demo reader used them.
        task_emb: the task embedding the policy was trained with (``None``: no task token).
    """

    name: str
    env_args: dict[str, Any]
    obs_keys: dict[str, list[str]]
    task_emb: tuple[float, ...] | None = None

    def embedding(self) -> np.ndarray | None:
        return None if self.task_emb is None else np.asarray(self.task_emb, dtype=np.float32)

    def to_dict(self) -> dict[str, Any]:
        """Plain types (checkpoints load with torch's ``weights_only``)."""
        return {
            "name": self.name,
            "env_args": self.env_args,
            "obs_keys": {k: list(v) for k, v in self.obs_keys.items()},
            "task_emb": None if self.task_emb is None else list(self.task_emb),
        }

    @staticmethod
    def from_dict(d: dict[str, Any]) -> EvalTask:
        emb = d.get("task_emb")
        return EvalTask(
            str(d["name"]),
            dict(d["env_args"]),
            {k: list(v) for k, v in d["obs_keys"].items()},
            None if emb is None else tuple(float(x) for x in emb),
        )
