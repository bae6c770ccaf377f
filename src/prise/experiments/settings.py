"""What a study run was run with, so a resumed study never reuses a finished run whose settings
have changed since (a new k in a config, another step budget) as if it were this study's.

The settings are the run's config chain (each file's ``config:`` parent first, then its own keys)
and the study's overrides, flattened to dotted keys (``model.init_args.chunk_size``). The study
writes them to ``<run>/study_settings.json`` when the run finishes; before it skips a finished
run it compares them with what it would run now and names every key that differs.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from prise.core.atomic_write import write_text_atomic
from prise.core.class_paths import current_class_paths

SETTINGS_FILE = "study_settings.json"
# where a run is written and on how many devices, not what it is: never a difference; and the
# stage-I checkpoint's path, which the plan names by the job that makes it
IGNORED = (
    "trainer.default_root_dir",
    "ckpt_path",
    "experiment",
    "trainer.devices",
    "trainer.strategy",
    "model.init_args.pretrained",
)


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _config_chain(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    if path.resolve() in seen:
        raise ValueError(f"{path}: its `config:` chain includes itself")
    try:
        tree = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ValueError(f"{path}: cannot read this config ({err})") from err
    flat: dict[str, Any] = {}
    parent = tree.pop("config", None)
    if parent is not None:
        flat.update(_config_chain(path.parent / str(parent), (*seen, path.resolve())))
    flat.update(_flatten(tree))
    return flat


def run_settings(config: str | Path, overrides: Sequence[str]) -> dict[str, Any]:
    """The flattened settings of ``prise fit --config config *overrides`` (``--key=value`` each)."""
    settings = _config_chain(Path(config))
    for arg in overrides:
        key, sep, value = arg.removeprefix("--").partition("=")
        if not sep:
            raise ValueError(f"override {arg!r}: expected --key=value")
        settings[key] = yaml.safe_load(value)
    return {k: v for k, v in sorted(settings.items()) if k not in IGNORED}


def write_settings(folder: Path, settings: Mapping[str, Any]) -> Path:
    """Record a finished run's settings in its folder."""
    return write_text_atomic(folder / SETTINGS_FILE, json.dumps(dict(settings), indent=1, default=str))


def settings_changes(folder: Path, settings: Mapping[str, Any]) -> list[str]:
    """``key: then -> now`` for every setting that differs from the run's record (none when the
    run has no record: it predates them)."""
    path = folder / SETTINGS_FILE
    if not path.is_file():
        return []
    try:
        then = current_class_paths(json.loads(path.read_text()))  # a record of the earlier layout
        then = {k: v for k, v in then.items() if k not in IGNORED}  # a record from before a key was ignored
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not JSON ({err}); move it away to reuse the run unchecked") from err
    now = json.loads(json.dumps(dict(settings), default=str))  # the same types as the record
    missing = object()
    return [
        f"{k}: {then.get(k, '(unset)')} -> {now.get(k, '(unset)')}"
        for k in sorted(set(then) | set(now))
        if then.get(k, missing) != now.get(k, missing)
    ]
