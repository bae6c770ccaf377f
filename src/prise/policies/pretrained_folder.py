"""A policy as a Hub-ready folder: ``config.json`` (the module's class, its hyperparameters, the
tasks and environments it rolls out in), ``model.safetensors`` (every weight) and, for skill-token
policies, ``skill_vocabulary.json``; plus a README model card.

Loading reads JSON and safetensors only, never a pickle, so a folder from anyone is safe to load,
and needs neither the checkpoint nor the stage-I file it was trained from (the stage-I record is
in the hyperparameters). ``push_to_hub`` uploads such a folder with ``huggingface_hub``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from prise.core.atomic_write import atomic_dir
from prise.policies.loading import load_policy, module_class
from prise.training.module import EVAL_TASKS_KEY, MODULE_KEY, PriseLightningModule

CONFIG, WEIGHTS, VOCABULARY, CARD = "config.json", "model.safetensors", "skill_vocabulary.json", "README.md"
FORMAT = 1


class PretrainedFolderError(ValueError):
    """A folder that is not a policy folder of ours; the message names the file and key."""


def _plain(value: Any, where: str) -> Any:
    """``value`` as JSON types (tuples as lists), or an error naming what is not."""
    if isinstance(value, dict):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"{where}: a {type(value).__name__} cannot go into {CONFIG}")


def export_checkpoint(ckpt_path: str | Path, out: str | Path) -> Path:
    """Write the policy of a `prise fit` checkpoint as a folder at ``out`` (refused if it exists)."""
    module, checkpoint = load_policy(ckpt_path)
    return save_pretrained(module, out, step=int(checkpoint.get("global_step", 0)), source=str(ckpt_path))


def save_pretrained(module: PriseLightningModule, out: str | Path, step: int = 0, source: str = "") -> Path:
    """Write ``module`` as a policy folder at ``out``, built under a temp name and renamed whole."""
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out}: exists; choose a new --out (a policy folder is never written into)")
    hparams = {k: v for k, v in dict(module.hparams).items() if not k.startswith("_")}
    stage1 = hparams.get("stage1")
    vocabulary = stage1.get("vocabulary") if isinstance(stage1, dict) else None
    if vocabulary is not None:
        hparams["stage1"] = {k: v for k, v in stage1.items() if k != "vocabulary"}
    config = {
        "format": FORMAT,
        MODULE_KEY: f"{type(module).__module__}.{type(module).__qualname__}",
        "method": module.method_name,
        "global_step": step,
        "source": source,
        "hyper_parameters": _plain(hparams, "hyper_parameters"),
        EVAL_TASKS_KEY: [t.to_dict() for t in module.eval_tasks],
    }
    with atomic_dir(out) as tmp:
        (tmp / CONFIG).write_text(json.dumps(config, indent=1))
        # a copy of each tensor: safetensors refuses tensors that share memory (tied weights)
        weights = {k: v.detach().cpu().contiguous().clone() for k, v in module.state_dict().items()}
        save_file(weights, str(tmp / WEIGHTS), metadata={"format": "pt", "prise_module": config[MODULE_KEY]})
        (tmp / WEIGHTS).chmod(0o644)  # safetensors writes 0600; a folder is for sharing
        if vocabulary is not None:
            (tmp / VOCABULARY).write_text(json.dumps(_plain(vocabulary, "vocabulary")))
        (tmp / CARD).write_text(_model_card(config))
    return out


def _model_card(config: dict[str, Any]) -> str:
    tasks = ", ".join(t.get("name", "?") for t in config[EVAL_TASKS_KEY]) or "none recorded"
    return (
        "---\nlibrary_name: prise\ntags: [robotics, imitation-learning, prise]\n---\n\n"
        f"# {config['method']} policy ({config[MODULE_KEY].rsplit('.', 1)[-1]})\n\n"
        "Trained with prise (PRISE: LLM-style sequence compression for learning temporal action "
        "abstractions in control, Zheng et al., ICML 2024), step "
        f"{config['global_step']}. Tasks it rolls out in: {tasks}.\n\n"
        "    prise eval --pretrained <this folder> --episodes 40\n\n"
        "    from prise.policies.pretrained_folder import from_pretrained\n"
        "    policy = from_pretrained('<this folder>')\n"
    )


def push_to_hub(folder: str | Path, repo_id: str, private: bool = False, api: Any = None) -> str:
    """Upload a policy folder to the Hugging Face Hub as model repo ``repo_id`` (made if absent);
    ``api``: an ``huggingface_hub.HfApi`` (default: one with the saved login). Returns the commit URL."""
    from huggingface_hub import HfApi

    folder = Path(folder)
    load_config(folder)  # only a policy folder goes up
    api = api or HfApi()
    api.create_repo(repo_id, repo_type="model", private=private, exist_ok=True)
    info = api.upload_folder(folder_path=str(folder), repo_id=repo_id, repo_type="model",
                             commit_message="prise export")  # fmt: skip
    return str(getattr(info, "commit_url", info))


def from_pretrained(folder: str | Path, device: str = "cpu") -> PriseLightningModule:
    """The policy a folder of :func:`save_pretrained` holds (JSON and safetensors only)."""
    return load_pretrained(folder, device)[0]


def load_pretrained(folder: str | Path, device: str = "cpu") -> tuple[PriseLightningModule, dict[str, Any]]:
    """The policy and its ``config.json`` (``global_step``, ``method``, ...)."""
    folder = Path(folder)
    config = load_config(folder)
    hparams = dict(config["hyper_parameters"])
    if (folder / VOCABULARY).is_file():
        vocabulary = json.loads((folder / VOCABULARY).read_text())
        hparams["stage1"] = {**hparams.get("stage1", {}), "vocabulary": vocabulary}
    name = str(config[MODULE_KEY])
    cls = module_class(name) if name.startswith("prise.") else None
    if not (isinstance(cls, type) and issubclass(cls, PriseLightningModule)):  # nothing else is built
        raise PretrainedFolderError(f"{folder / CONFIG} [{MODULE_KEY}]: {name!r} is not a prise policy class")
    module = cls(**hparams)
    if not (folder / WEIGHTS).is_file():
        raise PretrainedFolderError(f"{folder / WEIGHTS}: missing")
    try:
        weights = load_file(str(folder / WEIGHTS), device="cpu")
    except Exception as err:  # safetensors raises its own error type for bad files
        raise PretrainedFolderError(f"{folder / WEIGHTS}: not readable safetensors ({err})") from err
    checkpoint = {"state_dict": weights, EVAL_TASKS_KEY: config.get(EVAL_TASKS_KEY, [])}
    module.on_load_checkpoint(checkpoint)
    module.load_state_dict(checkpoint["state_dict"], strict=True)
    return module.to(torch.device(device)).eval(), config


def load_config(folder: Path) -> dict[str, Any]:
    """A policy folder's ``config.json``, checked."""
    path = folder / CONFIG
    if not path.is_file():
        raise PretrainedFolderError(f"{path}: missing; expected a folder written by `prise export`")
    try:
        config = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise PretrainedFolderError(f"{path}: not JSON ({err})") from err
    for key in ("format", MODULE_KEY, "hyper_parameters"):
        if key not in config:
            raise PretrainedFolderError(f"{path} [{key}]: missing key")
    if config["format"] != FORMAT:
        raise PretrainedFolderError(f"{path} [format]: {config['format']}; this prise reads {FORMAT}")
    return config
