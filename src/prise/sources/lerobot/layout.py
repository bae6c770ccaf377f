"""LeRobotDataset on disk (v3.0, and v2.1 for reading): where its files are, what ``meta/info.json``
declares, and each episode's place in the data and video files.

v3.0 packs many episodes into each file: ``data/chunk-XXX/file-YYY.parquet`` (one row per frame),
``videos/<key>/chunk-XXX/file-YYY.mp4`` (episodes one after another), and ``meta/episodes/...parquet``
saying where each episode lies (rows ``dataset_from_index``-``dataset_to_index``, a video's
``from_timestamp``-``to_timestamp``). v2.1 has one parquet and one mp4 per episode and JSON-lines
metadata (``meta/episodes.jsonl``, ``meta/tasks.jsonl``). Read with pyarrow, as LeRobot does; the
``lerobot`` package itself cannot be installed beside torch 2.13 (docs/FIELD_NOTES in shared/).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

INFO = "meta/info.json"
STATS = "meta/stats.json"
TASKS_V3 = "meta/tasks.parquet"
TASKS_V21 = "meta/tasks.jsonl"
EPISODES_V21 = "meta/episodes.jsonl"
EPISODES_V3 = "meta/episodes"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
VIDEO_PATH_V21 = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
EPISODES_PATH = EPISODES_V3 + "/" + CHUNK_FILE + ".parquet"
# columns every LeRobot frame has beside its features' own
FRAME_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
VERSIONS = ("v2.1", "v3.0")


class LeRobotFormatError(ValueError):
    """A LeRobot dataset that does not follow the format; the message names the file and key."""

    def __init__(self, path: str | Path, problem: str, key: str | None = None) -> None:
        super().__init__(f"{path}" + (f" [{key}]" if key else "") + f": {problem}")
        self.path, self.key, self.problem = str(path), key, problem


@dataclass
class EpisodeEntry:
    """Where one episode lies: its rows in a data file, its span in each camera's video file."""

    index: int
    length: int
    tasks: list[str]
    data_file: Path  # its rows there are those whose ``episode_index`` is ``index``
    videos: dict[str, tuple[Path, float]] = field(default_factory=dict)  # key -> (file, from_timestamp)


@dataclass
class LeRobotInfo:
    """What ``meta/info.json`` declares (the fields we use; the rest are kept in ``raw``)."""

    root: Path
    version: str
    fps: float
    features: dict[str, dict[str, Any]]
    chunks_size: int
    data_path: str
    video_path: str | None
    raw: dict[str, Any]

    @property
    def video_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f.get("dtype") == "video"]

    @property
    def image_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f.get("dtype") == "image"]

    @property
    def lowdim_keys(self) -> list[str]:
        """Numeric per-frame features: ``action``, ``observation.*`` vectors, ``next.reward`` ..."""
        skip = {"video", "image", "string"}
        return [k for k, f in self.features.items() if k not in FRAME_COLUMNS and f.get("dtype") not in skip]


def is_lerobot_dataset(root: str | Path) -> bool:
    """A folder holding ``meta/info.json`` is a LeRobot dataset."""
    return (Path(root) / INFO).is_file()


def read_info(root: str | Path) -> LeRobotInfo:
    """Parse and check ``meta/info.json`` (its version, fps, features and path templates)."""
    root = Path(root)
    path = root / INFO
    if not path.is_file():
        raise LeRobotFormatError(path, "missing; a LeRobot dataset has meta/info.json (is this its root?)")
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise LeRobotFormatError(path, f"not JSON ({err})") from err
    for key in ("codebase_version", "fps", "features"):
        if key not in raw:
            raise LeRobotFormatError(path, "missing key", key)
    version = str(raw["codebase_version"])
    if version not in VERSIONS:
        raise LeRobotFormatError(path, f"version {version!r}; expected one of {VERSIONS}", "codebase_version")
    features = raw["features"]
    if not isinstance(features, dict) or "action" not in features:
        raise LeRobotFormatError(path, "expected a mapping holding 'action'", "features")
    for key, spec in features.items():
        if not isinstance(spec, dict) or "dtype" not in spec or "shape" not in spec:
            raise LeRobotFormatError(path, "expected {dtype, shape, ...}", f"features.{key}")
    fps = float(raw["fps"])
    if fps <= 0:
        raise LeRobotFormatError(path, f"{fps}; expected frames per second > 0", "fps")
    v3 = version == "v3.0"
    default_data = DATA_PATH if v3 else "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
    return LeRobotInfo(
        root=root,
        version=version,
        fps=fps,
        features=features,
        chunks_size=int(raw.get("chunks_size", 1000)),
        data_path=str(raw.get("data_path", default_data)),
        video_path=raw.get("video_path"),
        raw=raw,
    )


def read_parquet(path: Path) -> Any:
    import pyarrow.parquet as pq  # here: `is_lerobot_dataset` is asked of every data_dir

    try:
        return pq.read_table(path)
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise LeRobotFormatError(path, f"not a readable parquet file ({err})") from err


def _jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        raise LeRobotFormatError(path, "missing")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as err:
                raise LeRobotFormatError(path, f"line {n} is not JSON ({err})") from err
    return rows


def read_tasks(info: LeRobotInfo) -> dict[int, str]:
    """task_index -> the task's text."""
    if info.version == "v2.1":
        return {int(r["task_index"]): str(r["task"]) for r in _jsonl(info.root / TASKS_V21)}
    path = info.root / TASKS_V3
    if not path.is_file():
        raise LeRobotFormatError(path, "missing")
    table = read_parquet(path).to_pydict()
    # pandas writes the task text as the index ("task", or "__index_level_0__" if unnamed)
    text = table.get("task") or table.get("__index_level_0__")
    if text is None or "task_index" not in table:
        raise LeRobotFormatError(path, f"columns {sorted(table)}; expected task and task_index")
    return {int(i): str(t) for i, t in zip(table["task_index"], text, strict=True)}


def read_episodes(info: LeRobotInfo) -> list[EpisodeEntry]:
    """Every episode's entry, in episode order."""
    if info.version == "v2.1":
        return _episodes_v21(info)
    files = sorted((info.root / EPISODES_V3).rglob("*.parquet"))
    if not files:
        raise LeRobotFormatError(info.root / EPISODES_V3, "no episode metadata (*.parquet)")
    entries = []
    for path in files:
        table = read_parquet(path).to_pylist()
        for row in table:
            for key in ("episode_index", "length", "data/chunk_index", "data/file_index"):
                if key not in row:
                    raise LeRobotFormatError(path, "missing column", key)
            data = info.root / info.data_path.format(
                chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
            )
            videos = {}
            for key in info.video_keys:
                chunk, file = row.get(f"videos/{key}/chunk_index"), row.get(f"videos/{key}/file_index")
                if chunk is None or file is None or not info.video_path:
                    raise LeRobotFormatError(path, "missing column", f"videos/{key}/chunk_index")
                video = info.root / info.video_path.format(video_key=key, chunk_index=chunk, file_index=file)
                videos[key] = (video, float(row.get(f"videos/{key}/from_timestamp") or 0.0))
            entries.append(
                EpisodeEntry(
                    index=int(row["episode_index"]),
                    length=int(row["length"]),
                    tasks=[str(t) for t in row.get("tasks") or []],
                    data_file=data,
                    videos=videos,
                )
            )
    return sorted(entries, key=lambda e: e.index)


def _episodes_v21(info: LeRobotInfo) -> list[EpisodeEntry]:
    video_path = (
        info.video_path or "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
    )
    entries = []
    for row in _jsonl(info.root / EPISODES_V21):
        index = int(row["episode_index"])
        where = {"episode_chunk": index // info.chunks_size, "episode_index": index}
        entries.append(
            EpisodeEntry(
                index=index,
                length=int(row["length"]),
                tasks=[str(t) for t in row.get("tasks") or []],
                data_file=info.root / info.data_path.format(**where),
                videos={
                    k: (info.root / video_path.format(video_key=k, **where), 0.0) for k in info.video_keys
                },
            )
        )
    return sorted(entries, key=lambda e: e.index)


def our_key(feature: str) -> str:
    """The demo-file key of a LeRobot feature: ``observation.images.agentview`` -> ``agentview``,
    ``observation.state`` -> ``state`` (the reverse of :func:`lerobot_key`)."""
    for prefix in ("observation.images.", "observation."):
        if feature.startswith(prefix):
            return feature[len(prefix) :].replace(".", "_")
    return feature.replace(".", "_")


def lerobot_key(key: str, image: bool) -> str:
    """The LeRobot feature of a demo-file observation key (cameras under ``observation.images``)."""
    return f"observation.images.{key}" if image else f"observation.{key}"
