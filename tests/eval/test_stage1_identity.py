"""A stage I is the same model when its weights and vocabulary are, whatever folder or code
version wrote its checkpoint file (the file also records its run folder)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from prise.eval.stage1_identity import stage1_weights_hash, weights_hash


def _checkpoint(path: Path, folder: str, weight: float, vocabulary: list[list[int]]) -> Path:
    """A checkpoint like Lightning's: weights, a vocabulary and a callback state naming its folder."""
    checkpoint = {
        "state_dict": {"encoder.weight": torch.full((2, 3), weight), "codebook": torch.arange(4.0)},
        "skill_vocabulary": {"tokens": vocabulary},
        "callbacks": {"ModelCheckpoint": {"dirpath": f"/runs/{folder}/checkpoints"}},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(checkpoint, path)
    return path


def test_the_same_weights_in_another_folder_are_the_same_stage_one(tmp_path: Path) -> None:
    first = _checkpoint(tmp_path / "s7" / "stage1.ckpt", "pretrain-s7", 0.5, [[0], [1, 1]])
    retrained = _checkpoint(tmp_path / "s7-1" / "stage1.ckpt", "pretrain-s7-1", 0.5, [[0], [1, 1]])
    sha = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert sha(first) != sha(retrained)  # the bytes differ: the folder is in the file
    assert stage1_weights_hash(first) == stage1_weights_hash(retrained)
    # other weights, or another vocabulary over the same weights, are another stage I
    other = _checkpoint(tmp_path / "b" / "stage1.ckpt", "pretrain-s7", 0.25, [[0], [1, 1]])
    relabelled = _checkpoint(tmp_path / "c" / "stage1.ckpt", "pretrain-s7", 0.5, [[0], [1, 1, 1]])
    assert len({stage1_weights_hash(p) for p in (first, other, relabelled)}) == 3


def test_the_hash_reads_names_dtypes_and_shapes_not_only_bytes() -> None:
    values = torch.arange(6.0)
    base = weights_hash({"a": values.reshape(2, 3)})
    assert base == weights_hash({"a": values.reshape(2, 3).clone()})
    assert base != weights_hash({"a": values.reshape(3, 2)})  # same bytes, another shape
    assert base != weights_hash({"b": values.reshape(2, 3)})  # another parameter's name
    assert base != weights_hash({"a": values.reshape(2, 3).double()})
    assert weights_hash({"x": torch.tensor(1.0), "y": torch.zeros(0)}).startswith("sha256:")  # 0-d, empty
