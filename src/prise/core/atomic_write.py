"""Writing files so that a crash never leaves a half-written one: a temp file, then a rename."""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def temp_path_for(path: Path) -> Path:
    """A hidden sibling of ``path``, unique to this process, on the same filesystem (so rename is atomic)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


# a write the user can fix (free space, permissions), as opposed to a bug
USER_FIXABLE_WRITE = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EROFS, errno.EPERM}


class FileWriteError(OSError):
    """A file could not be written for a reason the user can fix; the message names the file
    (not its temp file) and says what was kept.

    Args:
        code: the ``errno``.
        reason: the system's words for it (``No space left on device``).
        path: the file that was to be written.
        kept: what stayed as it was.
    """

    def __init__(self, code: int, reason: str, path: Path, kept: str) -> None:
        super().__init__(code, reason, str(path))
        self.kept = kept

    def __str__(self) -> str:
        return f"{self.filename}: could not be written ({self.strerror}); {self.kept}"


def write_failure(path: Path, err: OSError) -> FileWriteError:
    """The `FileWriteError` for ``err`` while writing ``path``, saying what stayed as it was."""
    kept = f"{path.name} as it was is kept" if path.exists() else "nothing was written"
    return FileWriteError(err.errno or 0, err.strerror or str(err), path, kept)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Write to the yielded temp path; on success it replaces ``path`` in one rename, on an error
    it is removed and ``path`` stays as it was. The folder is made first. Every writer of the
    project goes through this (or, for an HDF5 file written in steps, through `temp_path_for`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path_for(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        if err.errno not in USER_FIXABLE_WRITE or isinstance(err, FileWriteError):
            raise
        raise write_failure(path, err) from err
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Build a folder at the yielded temp path (beside ``path``, made empty); on success it
    becomes ``path`` in one rename, on an error it is removed, so ``path`` appears whole or not at
    all (the rename fails if ``path`` appeared meanwhile: a folder is never written into)."""
    path = Path(path)
    tmp = temp_path_for(path)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (creating its folder) and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def remove_stale_temp_files(folder: str | Path) -> list[Path]:
    """Delete the temp files (``.<name>.<pid>.tmp``) that processes no longer running left in
    ``folder`` (a killed writer never renames its temp file); returns what was removed."""
    removed = []
    for tmp in Path(folder).glob(".*.*.tmp"):
        pid = tmp.name[: -len(".tmp")].rpartition(".")[2]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        tmp.unlink(missing_ok=True)
        removed.append(tmp)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def free_path(path: Path) -> Path:
    """``path``, or ``path`` with ``-1``, ``-2``... before its suffix when taken: for writing beside
    a user's file instead of over it."""
    n, out = 1, path
    while out.exists():
        out = path.with_name(f"{path.stem}-{n}{path.suffix}")
        n += 1
    return out
