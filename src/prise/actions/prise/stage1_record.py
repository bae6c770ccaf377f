"""What a stage-III module keeps of its stage-I checkpoint, so its own checkpoints stand alone.

The record (network spec, data spec, skill vocabulary, where it was read from) is saved in the
stage-III module's hyperparameters; the stage-I weights become part of its ``state_dict``. A
stage-III checkpoint therefore rebuilds without the stage-I file, and a different file later
placed at the same path is never read into it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from prise.actions.prise.network import PriseModel
from prise.actions.prise.pretraining import VOCAB_KEY, build_prise_model
from prise.core.config_error import ConfigError
from prise.nn.observation_encoder import ObservationEncoder
from prise.nn.state_encoder import EncoderSpec, encoder_parts
from prise.nn.temporal_transformer import TemporalTransformer
from prise.training.checkpoint_file import CheckpointFileError, load_checkpoint
from prise.training.module import require_data_spec


class Stage1CheckpointError(CheckpointFileError):
    """A `pretrained:` path that is not a finished stage-I checkpoint; the message names it."""


def read_stage1(path: str | Path) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """``(record, PriseModel state_dict)`` of a stage-I checkpoint, with errors that name the file."""
    return stage1_of(load_stage1_checkpoint(path), path)


def load_stage1_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint dict of a stage-I file, or an error naming the file and what was expected."""
    path = Path(path)
    if path.is_dir():
        raise Stage1CheckpointError(
            f"{path}: a directory; expected a stage-I checkpoint file (checkpoints/prise_stage1.ckpt)"
        )
    if not path.is_file():
        raise FileNotFoundError(
            f"stage-I checkpoint not found: {path} (run stage I first, or set `model.init_args.pretrained`)"
        )
    checkpoint = load_checkpoint(path)
    hparams = checkpoint.get("hyper_parameters", {}) if isinstance(checkpoint, dict) else {}
    if not hparams.get("data_spec") or "network" not in hparams:
        raise Stage1CheckpointError(
            f"{path}: not a PrisePretraining checkpoint (no network/data_spec in its hyperparameters)"
        )
    return checkpoint


def stage1_of(checkpoint: dict[str, Any], path: str | Path) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """``(record, PriseModel state_dict)`` of a loaded stage-I checkpoint read from ``path``."""
    hparams = checkpoint["hyper_parameters"]
    record = {
        "path": str(path),
        "network": dict(hparams["network"]),
        "data_spec": dict(hparams["data_spec"]),
        "beta": float(hparams.get("beta", 1.0)),  # the stage-I decoder weight (GMM fine-tuning keeps it)
        "vocabulary": checkpoint.get(VOCAB_KEY),
        "global_step": int(checkpoint.get("global_step", 0)),
    }
    weights = {
        k.removeprefix("model."): v for k, v in checkpoint["state_dict"].items() if k.startswith("model.")
    }
    return record, weights


def stage1_model(pretrained: str | None, stage1: dict[str, Any] | None) -> tuple[dict[str, Any], PriseModel]:
    """The stage-I network of a stage-III module: rebuilt from its saved ``stage1`` record (weights
    then come from the module's own checkpoint), else read from the ``pretrained`` file."""
    if stage1 is not None:
        return dict(stage1), build_prise_model(stage1["network"], stage1["data_spec"])
    if pretrained is None:
        raise ValueError("a stage-I checkpoint is needed: set `pretrained`")
    record, weights = read_stage1(pretrained)
    model = build_prise_model(record["network"], record["data_spec"])
    model.load_state_dict(weights)
    return record, model


def baseline_encoder(
    pretrained: str | None,
    stage1: dict[str, Any] | None,
    freeze: bool,
    network: EncoderSpec,
    data_spec: dict[str, Any] | None,
    module: str,
) -> tuple[dict[str, Any] | None, dict[str, Any], ObservationEncoder, TemporalTransformer]:
    """A baseline's state encoder G: PRISE's stage-I one (from ``pretrained``, or the saved
    ``stage1`` record; its parameters frozen with ``freeze``), else a new one of ``network``'s
    sizes. Returns ``(stage-I record or None, data_spec, observation encoder, transformer)``."""
    if pretrained is None and stage1 is None:
        data_spec = require_data_spec(data_spec, module)
        obs_encoder, transformer = encoder_parts(
            data_spec["obs_shapes"], data_spec["task_emb_dim"], data_spec["history"], network
        )
        return None, data_spec, obs_encoder, transformer
    record, prise = stage1_model(pretrained, stage1)
    data_spec = dict(data_spec or record["data_spec"])
    check_data(record, data_spec)
    if freeze:
        for p in [*prise.obs_encoder.parameters(), *prise.transformer.parameters()]:
            p.requires_grad_(False)
    return record, data_spec, prise.obs_encoder, prise.transformer


def check_data(record: dict[str, Any], data_spec: dict[str, Any]) -> None:
    """The stage-III data must look like the stage-I data (same keys, shapes, history, task token)."""
    want, have = record["data_spec"], data_spec
    keys = ("obs_shapes", "history", "task_emb_dim", "action_dim")
    norm = {k: {n: list(s) for n, s in v.items()} if k == "obs_shapes" else v for k, v in want.items()}
    got = {k: {n: list(s) for n, s in v.items()} if k == "obs_shapes" else v for k, v in have.items()}
    diff = [k for k in keys if norm.get(k) != got.get(k)]
    if diff:
        raise ConfigError(
            f"the data does not match the stage-I checkpoint {record['path']}: "
            + "; ".join(f"{k}: checkpoint {norm.get(k)}, data {got.get(k)}" for k in diff)
            + " (set data.init_args.obs_keys / history / task_embedding as in pretraining)"
        )
