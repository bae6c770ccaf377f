"""A LeRobotDataset as a ``data_dir``: converted once into demo files in a cache, then read as ours.

Why a cache rather than reading parquet and mp4 per window: a window needs T+K frames from the
middle of a video, and an mp4 seeks to its last keyframe and decodes forward, so every window
would decode tens of frames; bench/lerobot_data.py measures both (docs/PERFORMANCE.md). The
import is the one `prise-data lerobot import` runs, so a cached set and an imported one are the
same files. The cache is keyed by the set's files (`folder_fingerprint`): an edited set converts
again, an unchanged one never does; concurrent runs convert it once (a file lock), and a
conversion that fails or is killed leaves no cache behind (`atomic_dir`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from filelock import FileLock
from rich.console import Console
from rich.progress import Progress

from prise.core.atomic_write import atomic_dir
from prise.data.folder_formats import cache_root, folder_fingerprint
from prise.sources.lerobot.layout import is_lerobot_dataset


class LeRobotFolderFormat:
    """The `DemoFolderFormat` of LeRobotDataset folders (a ``meta/info.json``; v3.0 or v2.1)."""

    name = "lerobot"

    def claims(self, folder: Path) -> bool:
        """Whether ``folder`` holds ``meta/info.json``."""
        return is_lerobot_dataset(folder)

    def cache_folder(self, folder: Path) -> Path:
        """Where the demo files converted from ``folder`` (as it is now) are kept."""
        return cache_root() / "lerobot" / f"{folder.resolve().name}-{folder_fingerprint(folder)}"

    def demo_folder(self, folder: Path) -> Path:
        """The cached demo files of ``folder``, converted now if this version has none yet."""
        target = self.cache_folder(folder)
        if target.is_dir():
            return target
        # here, not at the top: every datamodule loads this format to ask `claims`, and the
        # converter's imports (PyAV, the writers, the env tables) cost about a second
        from prise.sources.lerobot.conversion import import_dataset

        target.parent.mkdir(parents=True, exist_ok=True)
        with FileLock(target.parent / f".{target.name}.lock"):
            if target.is_dir():  # another run converted it while this one waited
                return target
            print(
                f"{folder}: a LeRobot dataset; converting it once into demo files in {target}",
                file=sys.stderr,
            )
            start = time.perf_counter()
            with Progress(console=Console(stderr=True), transient=True) as bar:
                episodes = bar.add_task(f"converting {folder.name}", total=None)

                def progress(done: int, total: int) -> None:
                    bar.update(episodes, completed=done, total=total)

                with atomic_dir(target) as tmp:
                    summary = import_dataset(folder, tmp, progress=progress)
            seconds = time.perf_counter() - start
            print(
                f"{folder}: {summary.episodes} episodes -> {len(summary.written)} demo file(s) in "
                f"{seconds:.1f} s; later runs read the cache",
                file=sys.stderr,
            )
        return target


LEROBOT = LeRobotFolderFormat()
