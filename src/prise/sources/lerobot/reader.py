"""Read a LeRobotDataset (v3.0 or v2.1) episode by episode, one data file and one video stream per
camera open at a time, so a large set never sits in memory."""

from __future__ import annotations

import io
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from prise.core.video_file import VideoReader
from prise.sources.lerobot.layout import (
    EpisodeEntry,
    LeRobotFormatError,
    LeRobotInfo,
    our_key,
    read_episodes,
    read_info,
    read_parquet,
    read_tasks,
)


@dataclass
class LeRobotEpisode:
    """One episode as demo files hold it: actions, observations under our keys, upright frames."""

    index: int
    task: str
    actions: np.ndarray  # (T, A) float32
    obs: dict[str, np.ndarray]  # our key -> (T, ...); cameras (T, H, W, 3) uint8
    rewards: np.ndarray  # (T,) float32 (zeros when the set has no ``next.reward``)
    dones: np.ndarray  # (T,) uint8 (the last step when the set has no ``next.done``)


def _column(table: pa.Table, key: str, path: Path, shape: list[int]) -> np.ndarray:
    """A numeric feature's column as ``(rows, *shape)``, checked against ``features[key]``."""
    if key not in table.column_names:
        raise LeRobotFormatError(path, f"no column for feature {key!r} of meta/info.json", key)
    column = table.column(key).combine_chunks()
    if pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type):
        values = column.flatten().to_numpy(zero_copy_only=False)
    else:
        values = column.to_numpy(zero_copy_only=False)
    width = int(np.prod(shape)) if shape else 1
    if values.size != len(table) * width:
        got = values.size // max(len(table), 1)
        raise LeRobotFormatError(path, f"{got} value(s) per row; meta/info.json declares shape {shape}", key)
    return values.reshape(len(table), *shape) if shape and shape != [1] else values.reshape(len(table), -1)


def _images(table: pa.Table, key: str, path: Path) -> np.ndarray:
    """An ``image`` feature (PNG bytes in a struct column, LeRobot's image dtype) as frames."""
    from PIL import Image

    if key not in table.column_names:
        raise LeRobotFormatError(path, f"no column for feature {key!r} of meta/info.json", key)
    frames = []
    for cell in table.column(key).to_pylist():
        data = cell.get("bytes") if isinstance(cell, dict) else None
        if data is None:
            raise LeRobotFormatError(path, "an image without bytes (images kept as paths are not read)", key)
        frames.append(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))
    return np.stack(frames)


class LeRobotReader:
    """Episodes of a LeRobot dataset folder.

    Args:
        root: the dataset's root (holding ``meta/info.json``).
    """

    def __init__(self, root: str | Path) -> None:
        self.info: LeRobotInfo = read_info(root)
        self.tasks: dict[int, str] = read_tasks(self.info)
        self.episodes: list[EpisodeEntry] = read_episodes(self.info)
        self._table: tuple[Path, pa.Table, np.ndarray] | None = None
        self._videos: dict[str, VideoReader] = {}

    def _rows(self, entry: EpisodeEntry) -> pa.Table:
        if self._table is None or self._table[0] != entry.data_file:
            if not entry.data_file.is_file():
                raise LeRobotFormatError(entry.data_file, f"missing (episode {entry.index}'s data)")
            table = read_parquet(entry.data_file)
            if "episode_index" not in table.column_names:
                raise LeRobotFormatError(entry.data_file, "missing column", "episode_index")
            episodes = table.column("episode_index").to_numpy(zero_copy_only=False)
            self._table = (entry.data_file, table, episodes)
        _, table, episodes = self._table
        where = np.flatnonzero(episodes == entry.index)
        if len(where) != entry.length:
            raise LeRobotFormatError(
                entry.data_file,
                f"{len(where)} rows of episode {entry.index}; its metadata says {entry.length}",
                "episode_index",
            )
        if len(where) and where[-1] - where[0] + 1 != len(where):
            raise LeRobotFormatError(entry.data_file, f"episode {entry.index}'s rows are not contiguous")
        return table.slice(int(where[0]), len(where)) if len(where) else table.slice(0, 0)

    def _frames(self, key: str, entry: EpisodeEntry) -> np.ndarray:
        path, start = entry.videos[key]
        reader = self._videos.get(key)
        if reader is None or reader.path != path:
            if reader is not None:
                reader.close()
            reader = self._videos[key] = VideoReader(path, self.info.fps)
        return reader.read(start, entry.length)

    def read(self, entry: EpisodeEntry) -> LeRobotEpisode:
        """One episode's arrays."""
        rows = self._rows(entry)
        path, features = entry.data_file, self.info.features
        actions = _column(rows, "action", path, list(features["action"]["shape"])).astype(np.float32)
        obs: dict[str, Any] = {}
        for key in self.info.lowdim_keys:
            if key.startswith("observation."):
                obs[our_key(key)] = _column(rows, key, path, list(features[key]["shape"]))
        for key in self.info.image_keys:
            obs[our_key(key)] = _images(rows, key, path)
        for key in self.info.video_keys:
            obs[our_key(key)] = self._frames(key, entry)
        n = entry.length
        rewards = np.zeros(n, dtype=np.float32)
        if "next.reward" in features:
            rewards = _column(rows, "next.reward", path, [1]).reshape(n).astype(np.float32)
        dones = np.zeros(n, dtype=np.uint8)
        if "next.done" in features:
            dones = _column(rows, "next.done", path, [1]).reshape(n).astype(np.uint8)
        elif n:
            dones[-1] = 1
        task = entry.tasks[0] if entry.tasks else self._task_of(rows, path)
        return LeRobotEpisode(entry.index, task, actions, obs, rewards, dones)

    def _task_of(self, rows: pa.Table, path: Path) -> str:
        if "task_index" not in rows.column_names or not len(rows):
            raise LeRobotFormatError(
                path, "no task for the episode (no tasks in its metadata, no task_index)"
            )
        index = int(rows.column("task_index")[0].as_py())
        if index not in self.tasks:
            raise LeRobotFormatError(path, f"task_index {index} is not in the task table", "task_index")
        return self.tasks[index]

    def __iter__(self) -> Iterator[LeRobotEpisode]:
        try:
            for entry in self.episodes:
                yield self.read(entry)
        finally:
            self.close()

    def close(self) -> None:
        for reader in self._videos.values():
            reader.close()
        self._videos.clear()
        self._table = None
