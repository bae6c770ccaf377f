"""Writing one task's demos as an HDF5 file in LIBERO's layout (`prise.data.demo_file`),
atomically: a temp file, renamed onto the destination under a lock."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np
from filelock import FileLock

from prise.core.atomic_write import temp_path_for
from prise.core.image_convention import UPRIGHT
from prise.data.demo_file import is_image


@dataclass
class EpisodeRecord:
    """One demonstration to write: per-step actions, observations, rewards and dones."""

    actions: np.ndarray
    obs: dict[str, np.ndarray]
    rewards: np.ndarray
    dones: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)  # e.g. what reproduces the episode's reset


class DemoFileWriter:
    """Writes a LIBERO-layout file atomically: into ``<path>.tmp``, renamed onto ``path`` on success.

    Use as a context manager; an exception inside leaves no file at ``path`` and removes the temp file.

    Args:
        path: destination ``{task}_demo.hdf5``.
        problem_info: stored as JSON in ``data.attrs["problem_info"]`` (include ``language_instruction``).
        env_args: stored as JSON in ``data.attrs["env_args"]``: all that is needed to recreate the env.
        image_convention: how stored images are oriented (see :mod:`prise.core.image_convention`).
        compression: h5py compression of low-dim datasets (``"gzip"``, ``"lzf"`` or ``None``).
        image_compression: h5py compression of image datasets. ``None`` (the default) loads training
            windows fastest (about twice lzf's rate); ``"lzf"`` makes files ~2.2x smaller.
        before_replace: called with ``path`` just before the rename, under a lock of ``path``
            (``.<name>.lock`` beside it) that every writer of ``path`` takes: a check that what is
            there now may be replaced (another process may have written it meanwhile). If it
            raises, the temp file is removed and ``path`` stays as it is.
    """

    def __init__(
        self,
        path: str | Path,
        problem_info: Mapping[str, Any],
        env_args: Mapping[str, Any],
        image_convention: str = UPRIGHT,
        compression: str | None = "gzip",
        image_compression: str | None = None,
        before_replace: Callable[[Path], None] | None = None,
    ) -> None:
        self.path = Path(path)
        self.before_replace = before_replace
        self.tmp_path = temp_path_for(self.path)
        self.problem_info, self.env_args = dict(problem_info), dict(env_args)
        self.image_convention, self.compression = image_convention, compression
        self.image_compression = image_compression
        self.num_demos, self.total = 0, 0
        self._file: h5py.File | None = None

    def __enter__(self) -> DemoFileWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self.tmp_path, "w")
        grp = self._file.create_group("data")
        grp.attrs["problem_info"] = json.dumps(self.problem_info)
        grp.attrs["env_args"] = json.dumps(self.env_args)
        grp.attrs["macros_image_convention"] = self.image_convention
        return self

    def add(self, episode: EpisodeRecord) -> None:
        """Append one demonstration as ``data/demo_<n>``."""
        assert self._file is not None, "use DemoFileWriter as a context manager"
        n = int(episode.actions.shape[0])
        d = self._file["data"].create_group(f"demo_{self.num_demos}")
        d.attrs["num_samples"] = n
        for key, value in episode.attrs.items():
            d.attrs[key] = value
        kw: dict[str, Any] = {"compression": self.compression} if self.compression else {}
        d.create_dataset("actions", data=episode.actions, **kw)
        d.create_dataset("rewards", data=episode.rewards, **kw)
        d.create_dataset("dones", data=episode.dones, **kw)
        obs = d.create_group("obs")
        for key, arr in episode.obs.items():
            if is_image(arr.shape, arr.dtype) and n:
                # One frame per chunk: training windows read a few frames at random offsets.
                img_kw = {"compression": self.image_compression} if self.image_compression else {}
                obs.create_dataset(key, data=arr, chunks=(1, *arr.shape[1:]), **img_kw)
            else:
                obs.create_dataset(key, data=arr, **kw)
        self.num_demos += 1
        self.total += n

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        assert self._file is not None
        try:
            if exc_type is None:
                self._file["data"].attrs["num_demos"] = self.num_demos
                self._file["data"].attrs["total"] = self.total
        finally:
            self._file.close()
        if exc_type is not None:
            self.tmp_path.unlink(missing_ok=True)
            return
        try:
            with FileLock(self.path.with_name(f".{self.path.name}.lock")):
                if self.before_replace is not None:
                    self.before_replace(self.path)
                os.replace(self.tmp_path, self.path)
        finally:
            self.tmp_path.unlink(missing_ok=True)
