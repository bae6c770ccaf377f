"""The demos a checkpoint was trained on: its `DemoDataModule`, rebuilt from the settings
Lightning saved inside it (``datamodule_hyper_parameters``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prise.data.datamodule import DemoDataModule


def datamodule_of(checkpoint: dict[str, Any], path: Path, **overrides: Any) -> DemoDataModule:
    """The checkpoint's datamodule, set up for fitting; ``overrides`` replace saved settings whose
    value is not ``None`` (e.g. ``data_dir`` when the demos moved).

    Raises:
        ValueError: the checkpoint holds no datamodule settings (not written by `prise fit`).
    """
    args = dict(checkpoint.get("datamodule_hyper_parameters") or {})
    if not args:
        raise ValueError(f"{path}: holds no datamodule settings; was it written by `prise fit`?")
    args = {k: v for k, v in args.items() if not k.startswith("_")}
    args.update({k: v for k, v in overrides.items() if v is not None})
    dm = DemoDataModule(**args)
    dm.setup("fit")
    return dm
