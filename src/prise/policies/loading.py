"""Loading any PRISE checkpoint from the file alone.

A checkpoint names its module's class path (``prise_module``, and LightningCLI's ``_class_path``);
`load_policy` imports that class and rebuilds the module from the checkpoint. Class paths of the
earlier layout are mapped to today's (`prise.core.class_paths`), so older checkpoints still load.
"""

from __future__ import annotations

import importlib
import io
from pathlib import Path
from typing import Any

import torch

from prise.core.class_paths import current_class_path
from prise.training.checkpoint_file import load_checkpoint
from prise.training.module import MODULE_KEY, PriseLightningModule


def module_class(class_path: str) -> type[PriseLightningModule]:
    """The LightningModule class at ``class_path`` (today's or the earlier layout's)."""
    module_name, _, cls_name = current_class_path(class_path).rpartition(".")
    return getattr(importlib.import_module(module_name), cls_name)


def load_policy(path: str | Path, device: str = "cpu") -> tuple[PriseLightningModule, dict[str, Any]]:
    """The module a PRISE checkpoint holds, rebuilt from the checkpoint alone, and the checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    checkpoint = load_checkpoint(path)
    hparams = checkpoint.get("hyper_parameters", {})
    class_path = checkpoint.get(MODULE_KEY) or hparams.get("_class_path")
    if not class_path:
        raise ValueError(f"{path}: not a checkpoint of a PRISE module (no `{MODULE_KEY}` entry)")
    cls = module_class(class_path)
    source: Path | io.BytesIO = path
    old = hparams.get("_class_path")
    if old and current_class_path(old) != old:  # Lightning imports it: hand it today's name
        hparams["_class_path"] = current_class_path(old)
        source = io.BytesIO()
        torch.save(checkpoint, source)
        source.seek(0)
    module = cls.load_from_checkpoint(source, map_location=device)
    return module.eval(), checkpoint
