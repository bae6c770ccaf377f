"""Other dataset layouts a ``data_dir`` may hold, read through a cache of our demo files.

`DemoDataModule` reads one layout, ``{task}_demo.hdf5`` files (LIBERO's). A folder in another
layout (a LeRobotDataset: ``meta/info.json``, parquet, mp4) is claimed by a `DemoFolderFormat`,
which converts it once into demo files in a cache and hands back that folder; every later run
reads the cache at the speed of our own files (docs/PERFORMANCE.md, "LeRobot conversion").

Formats are found through the ``prise.demo_folder_formats`` entry-point group (pyproject.toml),
so data/ needs no import of the packages that convert (`prise.sources`), and a package of a
user's own can add a layout the same way.
"""

from __future__ import annotations

import hashlib
import os
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Protocol, runtime_checkable

from prise.core.user_warning import warn_user

ENTRY_POINTS = "prise.demo_folder_formats"
CACHE_ENV = "PRISE_CACHE_DIR"  # where converted folders go; default ~/.cache/prise


@runtime_checkable
class DemoFolderFormat(Protocol):
    """A dataset layout the datamodule can read after converting it into demo files."""

    name: str

    def claims(self, folder: Path) -> bool:
        """Whether ``folder`` is a dataset in this layout."""
        ...

    def demo_folder(self, folder: Path) -> Path:
        """The folder of ``{task}_demo.hdf5`` files converted from ``folder`` (made if missing)."""
        ...


@cache
def registered_formats() -> tuple[DemoFolderFormat, ...]:
    """The formats installed under the ``prise.demo_folder_formats`` entry points."""
    formats = []
    for point in sorted(entry_points(group=ENTRY_POINTS), key=lambda p: p.name):
        try:
            fmt = point.load()
        except ImportError as err:  # a broken plugin must not stop runs on our own files
            warn_user(f"data_dir layout {point.name!r} ({point.value}) cannot be loaded ({err}); skipped")
            continue
        if not isinstance(fmt, DemoFolderFormat):
            raise TypeError(f"entry point {point.name} = {point.value}: not a DemoFolderFormat")
        formats.append(fmt)
    return tuple(formats)


def demo_folder_of(data_dir: str | Path) -> Path:
    """``data_dir`` itself when it holds our demo files; the converted cache of it when a
    registered format claims it."""
    folder = Path(data_dir)
    for fmt in registered_formats():
        if folder.is_dir() and fmt.claims(folder):
            return fmt.demo_folder(folder)
    return folder


def cache_root() -> Path:
    """Where converted folders are kept: ``$PRISE_CACHE_DIR``, else ``$XDG_CACHE_HOME/prise``,
    else ``~/.cache/prise`` (never inside the user's dataset, which may be read-only)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "prise"


def folder_fingerprint(folder: Path) -> str:
    """A short hash of every file's relative path, size and modification time under ``folder``
    (hidden files aside): a changed, added or removed file gives a new cache, never a stale one."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        rel = path.relative_to(folder)
        if any(part.startswith(".") for part in rel.parts):
            continue
        stat = path.stat()
        digest.update(f"{rel.as_posix()}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()[:16]
