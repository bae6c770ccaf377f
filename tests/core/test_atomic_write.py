"""Every writer goes through `atomic_path`: a reader sees the old file or the new one, never half,
a failed write leaves the old file and no temp file, and a dead writer's temp file is cleared."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from prise.core.atomic_write import atomic_dir, atomic_path, remove_stale_temp_files, temp_path_for
from prise.envs.episode_runner import EpisodeResult
from prise.eval.videos import save_video


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "results.json"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp != target  # same folder: the rename is atomic
        tmp.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old" and sorted(p.name for p in target.parent.iterdir()) == ["results.json"]


def test_a_video_is_written_through_a_temp_file_and_its_stale_temp_is_cleared(tmp_path: Path) -> None:
    frames = [np.full((16, 16, 3), v, dtype=np.uint8) for v in (0, 128, 255)]
    video = save_video(tmp_path / "videos" / "task.mp4", "task", [EpisodeResult(True, 2, frames)])
    assert video.read_bytes()[4:8] == b"ftyp"  # an mp4 file
    # a video writer killed halfway leaves a temp file the cleaner recognizes (a pid that is gone)
    dead = temp_path_for(video).with_name(f".{video.name}.999999999.tmp")
    dead.write_bytes(b"half")
    mine = temp_path_for(video)
    mine.write_bytes(b"half")  # this process's own, still writing: kept
    assert remove_stale_temp_files(video.parent) == [dead]
    assert mine.exists() and str(os.getpid()) in mine.name


def test_a_folder_appears_whole_or_not_at_all(tmp_path: Path) -> None:
    target = tmp_path / "exported"
    with pytest.raises(RuntimeError), atomic_dir(target) as tmp:
        (tmp / "config.json").write_text("{}")
        raise RuntimeError("killed halfway")
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its temp
    with atomic_dir(target) as tmp:
        assert tmp != target and not target.exists()
        (tmp / "config.json").write_text("{}")
    assert [p.name for p in tmp_path.iterdir()] == ["exported"] and (target / "config.json").is_file()
    with pytest.raises(OSError), atomic_dir(target) as tmp:  # an existing folder is never written into
        (tmp / "config.json").write_text("[]")
    assert (target / "config.json").read_text() == "{}" and [p.name for p in tmp_path.iterdir()] == [
        "exported"
    ]
