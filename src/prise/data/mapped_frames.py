"""Frames read straight from the page cache: an HDF5 file's contiguous datasets as memory-mapped
arrays, and the one copy of a window's steps into its batch.

LIBERO writes its frames uncompressed and unchunked, so each dataset is one run of bytes at a
known offset in the file. Mapped, a window's frames are a slice of that memory, copied once into
the batch (and flipped upright in that copy). Read through h5py, the same window cost a read into
a new array, a gather, a flip and a stack: ~0.23 ms per camera against ~0.07 ms mapped (13 frames
of 128x128x3, page cache, docs/PERFORMANCE.md). Chunked or compressed datasets have no single offset:
they are read through h5py as before.
"""

from __future__ import annotations

import mmap
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


class MappedFrames:
    """Memory-mapped views of one HDF5 file's contiguous datasets, made once per process (a
    mapping must not cross a fork; DataLoader workers make their own).

    Args:
        path: the HDF5 file (opened read-only).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._map: mmap.mmap | None = None
        self._pid: int | None = None
        self._views: dict[str, np.ndarray | None] = {}

    def view(self, name: str, file: Callable[[], Any]) -> np.ndarray | None:
        """Dataset ``name`` as an array over the mapped file, or ``None`` where it is not stored
        as one contiguous run (chunked, compressed, external, or not yet written). ``file`` opens
        the HDF5 file (an ``h5py.File``: the demo reader opens it, this module reads no HDF5
        itself), only the first time a name is asked for (an h5py lookup costs ~0.2 ms)."""
        if self._pid != os.getpid():
            self._map, self._pid, self._views = None, os.getpid(), {}
        if name not in self._views:
            ds = file()[name]
            offset = ds.id.get_offset() if ds.chunks is None and not ds.external else None
            if offset is None or ds.size == 0:
                self._views[name] = None
            else:
                if self._map is None:
                    with self.path.open("rb") as f:
                        self._map = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
                self._views[name] = np.ndarray(ds.shape, ds.dtype, buffer=self._map, offset=offset)
        return self._views[name]

    def __getstate__(self) -> dict[str, object]:
        return {"path": self.path, "_map": None, "_pid": None, "_views": {}}


def copy_steps(frames: np.ndarray, first: int, steps: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = frames[steps[i] - first]`` for every i, as block copies of each run of
    consecutive steps (a window's steps are consecutive but for repeats at an episode's ends).
    `np.take` does the same element by element, 2.6x slower for frames."""
    idx = steps - first
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = [0, *breaks.tolist()]
    ends = [*breaks.tolist(), len(idx)]
    for a, b in zip(starts, ends, strict=True):
        s = int(idx[a])
        np.copyto(out[a:b], frames[s : s + b - a])
