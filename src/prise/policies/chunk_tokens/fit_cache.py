"""`RepresentationFitCache`: a fitted chunk representation kept on disk, keyed by everything its
fit reads, so the five few-shot runs of one seed fit it once.

A representation is fitted on the pretraining demos of the seed's stage I, not on the task's
demos, so every task of a seed fits the same one (FSQ and RVQ: ~5 min each on 2 cores). The key
hashes what the fit sees: the chunks themselves (so the demos' actions, the horizon and the
stride), and for a representation fitted on the state what its latents are computed from (the
frozen encoder's weights and source files, and the demos' observations and task embeddings:
`LatentInputsDigest`; hashing them takes 0.1 s where encoding MT45 takes ~50 s, so a hit encodes
nothing), the representation's constructor state and initial weights, the global torch RNG
state, and the source files of its classes. A hit is what a fresh fit would give:
the fitted state and weights, and the RNG state after the fit is restored too, so the rest of the
run (the token decoder's initialization) is unchanged. Entries live under the cache root
(``$PRISE_CACHE_DIR``, default ~/.cache/prise) in ``representations/``; a file lock makes
concurrent runs of one seed fit once, and entries are written to a temp file, then renamed.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from filelock import FileLock
from torch import nn

from prise.actions.chunk_representation import ChunkRepresentation
from prise.core.atomic_write import atomic_path
from prise.core.user_warning import warn_user
from prise.data.folder_formats import cache_root

CACHE_FOLDER = "representations"
VERSION = 2  # 2: latents keyed by what they are computed from, not by their values


def _source_digest(*classes: type) -> str:
    """A hash of the source files of ``classes`` and their prise base classes: a changed fit is a new key."""
    digest = hashlib.sha256()
    paths = {
        inspect.getsourcefile(k) for c in classes for k in c.__mro__ if k.__module__.startswith("prise.")
    }
    for path in sorted(p for p in paths if p):
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def _update_tensors(digest: Any, tensors: dict[str, torch.Tensor]) -> None:
    for name, tensor in sorted(tensors.items()):
        digest.update(name.encode())
        digest.update(str(tensor.dtype).encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())


class LatentInputsDigest:
    """A hash of what a frozen encoder's latents of some episodes are computed from: its weights,
    the source files of its modules, and each episode's observations and task embedding, fed one
    episode at a time (the demos are read once, never held together).

    Args:
        encoder: the frozen state encoder whose latents the fit would read.
    """

    def __init__(self, encoder: nn.Module) -> None:
        self._digest = hashlib.sha256()
        self._digest.update(_source_digest(*{type(m) for m in encoder.modules()}).encode())
        _update_tensors(self._digest, encoder.state_dict())

    def add(self, episode: dict[str, Any]) -> None:
        """One more episode (``{"obs", "task_emb"}``), in the order the latents would be."""
        self._digest.update(b"episode")
        _update_tensors(self._digest, dict(episode["obs"]))
        if episode.get("task_emb") is not None:
            _update_tensors(self._digest, {"task_emb": episode["task_emb"]})

    def hexdigest(self) -> str:
        """The hash so far."""
        return self._digest.hexdigest()


def fit_key(representation: ChunkRepresentation, chunks: np.ndarray, latent_inputs: str | None) -> str:
    """The hex key of fitting ``representation`` (unfitted, as constructed) on ``chunks`` and the
    latents that ``latent_inputs`` (a `LatentInputsDigest`'s; ``None``: none) are computed from."""
    digest = hashlib.sha256()
    meta = {"version": VERSION, "name": representation.name, "state": representation.state()}
    digest.update(json.dumps(meta, sort_keys=True, default=str).encode())
    digest.update(_source_digest(type(representation)).encode())
    digest.update(np.ascontiguousarray(chunks, dtype=np.float64).tobytes())
    if latent_inputs is not None:
        digest.update(latent_inputs.encode())
    _update_tensors(digest, representation.state_dict())
    digest.update(torch.get_rng_state().numpy().tobytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class CachedFit:
    """A cache entry: the fitted representation's state and weights, the RNG state after its fit
    and the seconds the fit took when it ran."""

    state: dict[str, Any]
    weights: dict[str, torch.Tensor]
    rng_after: torch.Tensor
    fit_seconds: float

    def rebuild(self, cls: type[ChunkRepresentation]) -> ChunkRepresentation:
        """The fitted representation, and the RNG as the fit left it."""
        representation = cls(**self.state)
        representation.load_state_dict(self.weights)
        torch.set_rng_state(self.rng_after)
        return representation


class RepresentationFitCache:
    """The cache entry of one fit.

    Args:
        key: `fit_key` of the fit.
        root: the cache root (default: `prise.data.folder_formats.cache_root`).
    """

    def __init__(self, key: str, root: Path | None = None) -> None:
        self.key = key
        self.path = (root or cache_root()) / CACHE_FOLDER / f"{key[:32]}.pt"

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Held while one run looks up, and if need be fits and stores, this entry."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with FileLock(self.path.with_name(f".{self.path.name}.lock")):
            yield

    def load(self) -> CachedFit | None:
        """The entry, or ``None`` when there is none; an unreadable one is said and ignored (it is
        fitted again and replaced)."""
        if not self.path.is_file():
            return None
        try:
            data = torch.load(self.path, map_location="cpu", weights_only=True)
            if data.get("key") != self.key:
                raise ValueError("its key is another fit's")
            return CachedFit(data["state"], data["weights"], data["rng_after"], float(data["fit_seconds"]))
        except Exception as err:  # noqa: BLE001 - any broken entry is refitted, never trusted
            warn_user(f"{self.path}: a cached representation fit cannot be read ({err}); fitting it again")
            return None

    def store(self, representation: ChunkRepresentation, fit_seconds: float) -> None:
        """Keep a fitted representation (written to a temp file, then renamed)."""
        data = {
            "key": self.key,
            "state": representation.state(),
            "weights": {k: v.detach().cpu().clone() for k, v in representation.state_dict().items()},
            "rng_after": torch.get_rng_state(),
            "fit_seconds": float(fit_seconds),
            "written": time.time(),
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.path) as tmp:
            torch.save(data, tmp)
