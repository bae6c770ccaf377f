"""Write a LeRobotDataset v3.0 folder: frames in parquet, one mp4 stream per camera, several episodes
per file, the episode index, the task table, per-feature stats and ``meta/info.json``.

The folder is built under a temp name beside its destination and renamed into place when it is
complete; an existing destination is never written into.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from prise.core.atomic_write import atomic_dir
from prise.core.video_file import VideoWriter
from prise.data.demo_file import is_image
from prise.sources.lerobot.layout import (
    DATA_PATH,
    EPISODES_PATH,
    INFO,
    STATS,
    TASKS_V3,
    VIDEO_PATH,
    lerobot_key,
)
from prise.sources.lerobot.reader import LeRobotEpisode

PROVENANCE = "meta/prise.json"  # our own record (per demo file: name, env_args); LeRobot ignores it


def _vector_column(values: np.ndarray) -> pa.Array:
    """``(T, n)`` floats as a fixed-size list column (HF datasets' ``Sequence(length=n)``)."""
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float32).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, int(values.shape[1]))


class _Stats:
    """Running min, max, mean and std of one feature over every frame (LeRobot's stats.json)."""

    def __init__(self) -> None:
        self.count, self.sum, self.sq, self.min, self.max = 0, 0.0, 0.0, None, None

    def add(self, values: np.ndarray) -> None:
        values = values.astype(np.float64)
        self.count += values.shape[0]
        self.sum = self.sum + values.sum(axis=0)
        self.sq = self.sq + (values**2).sum(axis=0)
        low, high = values.min(axis=0), values.max(axis=0)
        self.min = low if self.min is None else np.minimum(self.min, low)
        self.max = high if self.max is None else np.maximum(self.max, high)

    def as_json(self) -> dict[str, Any]:
        mean = self.sum / max(self.count, 1)
        std = np.sqrt(np.maximum(self.sq / max(self.count, 1) - mean**2, 0.0))
        to_list = lambda a: np.asarray(a).tolist()  # noqa: E731
        return {"min": to_list(self.min), "max": to_list(self.max), "mean": to_list(mean),
                "std": to_list(std), "count": [self.count]}  # fmt: skip


class LeRobotWriter:
    """Build a LeRobotDataset v3.0 at ``root`` from episodes (:class:`LeRobotEpisode`).

    Args:
        root: the dataset folder to make; refused if it exists.
        fps: frames per second of the recording.
        robot_type: ``info.json``'s ``robot_type`` (``"sawyer"`` for MetaWorld, ``"panda"`` LIBERO).
        episodes_per_file: episodes packed into one data file and one video file per camera.
        codec: the video encoder (see :class:`VideoWriter`).
        crf: the encoder's constant rate factor (0: lossless within the colour format).
        pix_fmt: ``yuv420p`` (LeRobot's, plays everywhere) or ``yuv444p`` (near-lossless colour).
        provenance: per demo file written, what our importer needs to rebuild it exactly (``name``,
            ``problem_info``, ``env_args``, its ``episodes`` [first, end)); kept in ``meta/prise.json``.
    """

    tmp: Path  # the folder being built (from ``__enter__``)

    def __init__(
        self,
        root: str | Path,
        fps: float,
        robot_type: str | None = None,
        episodes_per_file: int = 50,
        codec: str = "libx264",
        crf: int = 18,
        pix_fmt: str = "yuv420p",
        provenance: list[dict[str, Any]] | None = None,
    ) -> None:
        self.root = Path(root)
        if self.root.exists():
            raise FileExistsError(
                f"{self.root}: exists; choose a new --out (a dataset is never written into)"
            )
        self._dir = atomic_dir(self.root)  # built under a temp name, renamed when whole
        self.fps, self.robot_type, self.per_file, self.codec = fps, robot_type, episodes_per_file, codec
        self.provenance = provenance or []
        self.crf, self.pix_fmt = crf, pix_fmt
        self.features: dict[str, dict[str, Any]] | None = None
        self.tasks: dict[str, int] = {}
        self.episodes: list[dict[str, Any]] = []
        self.stats: dict[str, _Stats] = {}
        self.frames = 0
        self._rows: list[pa.Table] = []
        self._videos: dict[str, VideoWriter] = {}
        self._file = 0
        self._names: dict[str, str] = {}  # our observation key -> its LeRobot feature

    def __enter__(self) -> LeRobotWriter:
        self.tmp = self._dir.__enter__()
        return self

    def _declare(self, episode: LeRobotEpisode) -> None:
        features: dict[str, dict[str, Any]] = {
            "action": {"dtype": "float32", "shape": [int(episode.actions.shape[1])], "names": None}
        }
        for key, values in episode.obs.items():
            camera = is_image(values.shape, values.dtype)  # the demo files' own rule
            self._names[key] = lerobot_key(key, image=camera)
            if camera:
                h, w, c = values.shape[1:]
                features[self._names[key]] = {
                    "dtype": "video", "shape": [h, w, c], "names": ["height", "width", "channels"]
                }  # fmt: skip
            else:
                features[self._names[key]] = {"dtype": "float32", "shape": [int(np.prod(values.shape[1:]))],
                                                  "names": None}  # fmt: skip
        for name, dtype in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                            ("index", "int64"), ("task_index", "int64")):  # fmt: skip
            features[name] = {"dtype": dtype, "shape": [1], "names": None}
        self.features = features

    def add(self, episode: LeRobotEpisode) -> None:
        """Append one episode (its task text registers in the task table)."""
        if self.features is None:
            self._declare(episode)
        assert self.features is not None
        n, index = int(episode.actions.shape[0]), len(self.episodes)
        task = self.tasks.setdefault(episode.task, len(self.tasks))
        columns: dict[str, pa.Array] = {"action": _vector_column(episode.actions)}
        self.stats.setdefault("action", _Stats()).add(episode.actions)
        entry: dict[str, Any] = {
            "episode_index": index, "tasks": [episode.task], "length": n,
            "data/chunk_index": 0, "data/file_index": self._file,
            "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
            "dataset_from_index": self.frames, "dataset_to_index": self.frames + n,
        }  # fmt: skip
        for key, values in episode.obs.items():
            name = self._names.get(key)
            if name is None:
                first = sorted(self._names)
                raise ValueError(f"episode {index}: observation {key!r} is not among the first one's {first}")
            if self.features.get(name, {}).get("dtype") == "video":
                writer = self._videos.get(name)
                if writer is None:
                    path = self.tmp / VIDEO_PATH.format(video_key=name, chunk_index=0, file_index=self._file)
                    writer = self._videos[name] = VideoWriter(
                        path, self.fps, self.codec, self.crf, self.pix_fmt
                    ).__enter__()
                start = writer.add(values)
                entry |= {
                    f"videos/{name}/chunk_index": 0, f"videos/{name}/file_index": self._file,
                    f"videos/{name}/from_timestamp": start,
                    f"videos/{name}/to_timestamp": start + n / self.fps,
                }  # fmt: skip
                # per-channel stats of pixels in [0, 1], as LeRobot keeps them (on every 10th frame)
                self.stats.setdefault(name, _Stats()).add(values[::10].reshape(-1, 3) / 255.0)
            else:
                flat = values.reshape(n, -1).astype(np.float32)
                columns[name] = _vector_column(flat)
                self.stats.setdefault(name, _Stats()).add(flat)
        frame = np.arange(n)
        columns |= {
            "timestamp": pa.array((frame / self.fps).astype(np.float32)),
            "frame_index": pa.array(frame.astype(np.int64)),
            "episode_index": pa.array(np.full(n, index, dtype=np.int64)),
            "index": pa.array(np.arange(self.frames, self.frames + n, dtype=np.int64)),
            "task_index": pa.array(np.full(n, task, dtype=np.int64)),
        }
        self._rows.append(pa.table(columns))
        self.episodes.append(entry)
        self.frames += n
        if len(self._rows) >= self.per_file:
            self._flush()

    def _flush(self) -> None:
        if self._rows:
            path = self.tmp / DATA_PATH.format(chunk_index=0, file_index=self._file)
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(pa.concat_tables(self._rows), path)
        assert self.features is not None
        for name, writer in self._videos.items():
            writer.__exit__(None, None, None)
            self.features[name]["info"] = writer.codec_info
        self._rows, self._videos = [], {}
        self._file += 1

    def _write_meta(self) -> None:
        assert self.features is not None
        episodes = pd.DataFrame(self.episodes)
        path = self.tmp / EPISODES_PATH.format(chunk_index=0, file_index=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        episodes.to_parquet(path, index=False)
        tasks = pd.DataFrame(
            {"task_index": list(self.tasks.values())}, index=pd.Index(list(self.tasks), name="task")
        )
        tasks.to_parquet(self.tmp / TASKS_V3)
        stats = {key: s.as_json() for key, s in self.stats.items()}
        for key, spec in self.features.items():
            if spec["dtype"] == "video" and key in stats:  # LeRobot's image stats are (3, 1, 1)
                stats[key] = {k: np.asarray(v).reshape(-1, 1, 1).tolist() if k != "count" else v
                              for k, v in stats[key].items()}  # fmt: skip
        (self.tmp / STATS).write_text(json.dumps(stats, indent=1))
        info = {
            "codebase_version": "v3.0", "robot_type": self.robot_type, "total_episodes": len(self.episodes),
            "total_frames": self.frames, "total_tasks": len(self.tasks), "chunks_size": 1000,
            "data_files_size_in_mb": 100, "video_files_size_in_mb": 200, "fps": self.fps,
            "splits": {"train": f"0:{len(self.episodes)}"}, "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if any(f["dtype"] == "video" for f in self.features.values()) else None,
            "features": self.features,
        }  # fmt: skip
        (self.tmp / INFO).write_text(json.dumps(info, indent=4))
        if self.provenance:
            (self.tmp / PROVENANCE).write_text(json.dumps({"files": self.provenance}, indent=1))

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            if exc_type is None:
                if not self.episodes:
                    raise ValueError(f"{self.root}: no episodes to write")
                self._flush()
                self._write_meta()
        except BaseException as err:
            exc_type, exc, tb = type(err), err, err.__traceback__
            raise
        finally:
            for writer in self._videos.values():
                writer.__exit__(ValueError, None, None)
            self._dir.__exit__(exc_type, exc, tb)  # the rename, or the temp folder removed
