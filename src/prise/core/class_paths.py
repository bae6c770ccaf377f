"""Class paths as configs and checkpoints spelled them before the packages by concern (issue 29),
mapped to today's, so a run, a checkpoint or an archived ``study_settings.json`` of the earlier
layout still reads as the same setting."""

from __future__ import annotations

from typing import Any

MOVED_MODULES: dict[str, str] = {
    "prise.lit.pretraining": "prise.actions.prise.pretraining",
    "prise.lit.skill_policy": "prise.policies.prise.skill_policy",
    "prise.lit.bc_policy": "prise.policies.bc.policy",
    "prise.lit.act_policy": "prise.policies.act.policy",
    "prise.callbacks.code_usage_plot": "prise.training.callbacks.code_usage_plot",
    "prise.callbacks.rollout_evaluation": "prise.training.callbacks.rollout_evaluation",
    "prise.callbacks.skill_tokenization": "prise.training.callbacks.skill_tokenization",
    "prise.tracking.wandb_logger": "prise.training.tracking.wandb_logger",
}


def current_class_path(class_path: str) -> str:
    """``class_path`` as it is spelled today (one of the earlier layout is mapped)."""
    module, _, name = class_path.rpartition(".")
    return f"{MOVED_MODULES[module]}.{name}" if module in MOVED_MODULES else class_path


def current_class_paths(value: Any) -> Any:
    """``value`` with every string that is a moved class path mapped, inside lists and dicts."""
    if isinstance(value, str):
        return current_class_path(value)
    if isinstance(value, list):
        return [current_class_paths(v) for v in value]
    if isinstance(value, dict):
        return {k: current_class_paths(v) for k, v in value.items()}
    return value
