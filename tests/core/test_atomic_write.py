"""Every writer goes through `atomic_path`: a reader sees the old file or the new one, never half,
a failed write leaves the old file and no temp file, and a dead writer's temp file is cleared."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from prise.core.atomic_write import atomic_path, remove_stale_temp_files, temp_path_for
from prise.eval.videos import save_gif


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "results.json"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp != target  # same folder: the rename is atomic
        tmp.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old" and sorted(p.name for p in target.parent.iterdir()) == ["results.json"]


def test_a_gif_is_written_through_it_and_its_stale_temp_is_cleared(tmp_path: Path) -> None:
    frames = [np.full((8, 8, 3), v, dtype=np.uint8) for v in (0, 128, 255)]
    gif = save_gif(tmp_path / "videos" / "task.gif", frames)
    assert gif.read_bytes()[:6] == b"GIF89a"
    # a GIF writer killed halfway leaves a temp file the cleaner recognizes (a pid that is gone)
    dead = temp_path_for(gif).with_name(f".{gif.name}.999999999.tmp")
    dead.write_bytes(b"GIF8")
    mine = temp_path_for(gif)
    mine.write_bytes(b"GIF8")  # this process's own, still writing: kept
    assert remove_stale_temp_files(gif.parent) == [dead]
    assert mine.exists() and str(os.getpid()) in mine.name
