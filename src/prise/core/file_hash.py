"""Content hashes of files, by their bytes (demo files, checkpoints): what provenance records."""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=256)
def _file_sha256(path: str, size: int, mtime_ns: int) -> str:
    with open(path, "rb") as f:
        return "sha256:" + hashlib.file_digest(f, "sha256").hexdigest()


def file_hash(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes (cached per process while its size and mtime hold)."""
    st = os.stat(path)
    return _file_sha256(str(Path(path).resolve()), st.st_size, st.st_mtime_ns)
