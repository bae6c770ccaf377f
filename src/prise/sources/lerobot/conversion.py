"""LeRobotDataset <-> our demo files (one ``{task}_demo.hdf5`` per task, LIBERO's layout).

Import streams episode by episode into one writer per task, each finished after its task's last
episode (a set grouped by task holds one file open); each file appears whole or not at all
(`DemoFileWriter`), a failed import removes the files it had finished, and an existing file is
never replaced. Export reads each demo file through
`DemoReader` (frames upright, as LeRobot keeps them) and writes a v3.0 folder with our per-file
record in ``meta/prise.json``, so an export imports back to the same files' actions, observations,
``problem_info`` and ``env_args``. A foreign set's tasks are matched to our environments by name:
a MetaWorld env name (``reach-v3``) or our instruction for one, or a LIBERO task's instruction;
anything else trains but cannot be rolled out, and the import says so. A matched task rolls out
only if the set's observations are ones our environment gives (our exports' are; a foreign set's
camera and state keys may not be: the import warns).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prise.core.benchmark import benchmark_of
from prise.core.image_convention import UPRIGHT
from prise.core.suites import DEMO_SUFFIX, MT50
from prise.core.user_warning import warn_user
from prise.data.demo_file_writer import DemoFileWriter, EpisodeRecord
from prise.data.demo_reader import DemoReader
from prise.sources.lerobot.layout import LeRobotFormatError, our_key
from prise.sources.lerobot.metaworld_texts import metaworld_tasks_of_text
from prise.sources.lerobot.reader import LeRobotEpisode, LeRobotReader
from prise.sources.lerobot.writer import PROVENANCE, LeRobotWriter

# a benchmark's control rate and robot, for info.json (MetaWorld: 5 MuJoCo steps of 2.5 ms per action)
FPS = {"metaworld": 80.0, "libero": 20.0}
ROBOT = {"metaworld": "sawyer", "libero": "panda"}
Progress = Callable[[int, int], None]  # (episodes done, episodes in all)


@dataclass
class ConversionSummary:
    """What a conversion wrote: files (import) or the dataset (export), episodes and frames."""

    written: list[str]
    episodes: int
    frames: int
    not_evaluable: list[str] = field(default_factory=list)  # tasks with no environment of ours


def _metaworld_name(text: str) -> str | None:
    """The MetaWorld task a LeRobot task text names: its env name, our instruction for it, or the
    text LeRobot's MetaWorld env gives it (when that text names one task only)."""
    if text in MT50:
        return text
    from prise.envs.metaworld import instruction_for

    ours = next((t for t in MT50 if instruction_for(t) == text), None)
    if ours is not None:
        return ours
    theirs = metaworld_tasks_of_text(text)
    return theirs[0] if len(theirs) == 1 else None


def _our_task(text: str, reader: LeRobotReader) -> tuple[str | None, dict[str, Any]]:
    """The task of ours a foreign set's task text names, and the env_args that build it: a
    MetaWorld env name or our instruction for one, or a LIBERO task's instruction."""
    name = _metaworld_name(text)
    if name is not None:
        return name, {"type": "metaworld", "env_name": name, "benchmark": "MT1"}
    from prise.envs.libero import task_of_instruction

    name = task_of_instruction(text)
    if name is not None:
        sizes = [reader.info.features[k]["shape"][0] for k in reader.info.video_keys + reader.info.image_keys]
        return name, {
            "type": "libero",
            "env_name": name,
            "env_kwargs": {"camera_heights": max(sizes, default=128)},
        }
    return None, {"type": "lerobot"}


def _env_observations(benchmark: str) -> tuple[dict[str, int], set[str] | None]:
    """What our ``benchmark`` environment gives: low-dim keys with their widths, and its camera
    keys (``None``: any ``<camera>_rgb``, as MetaWorld renders any camera)."""
    if benchmark == "metaworld":
        from prise.envs.metaworld import LOWDIM_WIDTHS

        return LOWDIM_WIDTHS, None
    from prise.envs.libero import CAMERA_OF_KEY
    from prise.envs.libero import LOWDIM_WIDTHS as LIBERO_WIDTHS

    return LIBERO_WIDTHS, set(CAMERA_OF_KEY)


def _foreign_observations(reader: LeRobotReader, benchmark: str) -> list[str]:
    """The set's observation keys our ``benchmark`` environment does not give (as it gives them)."""
    widths, cameras = _env_observations(benchmark)
    odd = []
    for feature in reader.info.lowdim_keys:
        key = our_key(feature)
        width = int(np.prod(reader.info.features[feature]["shape"]))
        if feature.startswith("observation.") and widths.get(key) != width:
            odd.append(f"{key} ({width},)")
    for feature in reader.info.video_keys + reader.info.image_keys:
        key = our_key(feature)
        known = key.endswith("_rgb") if cameras is None else key in cameras
        if not known:
            odd.append(key)
    return odd


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")[:120] or "task"


@dataclass
class _Target:
    name: str
    problem_info: dict[str, Any]
    env_args: dict[str, Any]


def _targets(reader: LeRobotReader, src: Path) -> tuple[dict[int, _Target], list[str]]:
    """Episode index -> the demo file it goes to; and the tasks no environment of ours can run."""
    source = {"root": str(src), "codebase_version": reader.info.version, "fps": reader.info.fps}
    record = src / PROVENANCE
    if record.is_file():  # our own export: each file as it was
        try:
            files = json.loads(record.read_text())["files"]
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise LeRobotFormatError(record, f"not our export's record ({err})") from err
        out = {}
        for f in files:
            target = _Target(f["name"], f["problem_info"], f["env_args"] | {"lerobot_import": source})
            out |= {i: target for i in range(f["episodes"][0], f["episodes"][1])}
        return out, []
    by_text: dict[str, _Target] = {}
    not_evaluable = []
    out = {}
    for entry in reader.episodes:
        text = entry.tasks[0] if entry.tasks else reader.tasks.get(0, "task")
        if text not in by_text:
            name, env_args = _our_task(text, reader)
            if name is None:
                name = _slug(text)
                not_evaluable.append(name)
            problem_info = {"task": name, "language_instruction": text, "domain_name": env_args["type"]}
            by_text[text] = _Target(
                name, problem_info, env_args | {"lerobot_import": source | {"task": text}}
            )
        out[entry.index] = by_text[text]
    return out, not_evaluable


def import_dataset(src: str | Path, out: str | Path, progress: Progress | None = None) -> ConversionSummary:
    """Convert the LeRobot dataset at ``src`` into demo files under ``out`` (refusing existing ones)."""
    src, out = Path(src), Path(out)
    reader = LeRobotReader(src)
    targets, not_evaluable = _targets(reader, src)
    missing = [e.index for e in reader.episodes if e.index not in targets]
    if missing:
        raise LeRobotFormatError(src / PROVENANCE, f"episodes {missing[:5]} are in no file of the record")
    paths = {t.name: out / f"{t.name}{DEMO_SUFFIX}" for t in targets.values()}
    existing = [str(p) for p in paths.values() if p.exists()]
    if existing:
        raise FileExistsError(
            f"{existing[0]}: exists; import into another --out (demo files are never replaced)"
        )
    for benchmark in sorted({t.env_args["type"] for t in targets.values()} & {"metaworld", "libero"}):
        odd = _foreign_observations(reader, benchmark)
        if odd:
            warn_user(
                f"{src}: observations {odd} are not ones our {benchmark} environment gives (it gives "
                f"{sorted(_env_observations(benchmark)[0])} and cameras): policies train on them, but "
                "cannot be rolled out in it unless the keys are renamed to ours"
            )
    texts = {t.name: str(t.problem_info.get("language_instruction", "")) for t in targets.values()}
    for name in not_evaluable:
        candidates = metaworld_tasks_of_text(texts[name])
        why = (
            f"names MetaWorld's {' and '.join(candidates)} alike (rename it in the set's tasks to one)"
            if candidates
            else "is no MetaWorld or LIBERO task we know"
        )
        warn_user(
            f"task {name!r} of {src} {why}: it trains, but cannot be evaluated (no rollout environment)"
        )
    frames = 0
    # a task's file is finished (renamed into place, its memory freed) after its last episode,
    # so a set grouped by task holds one file open at a time
    last = {targets[e.index].name: e.index for e in reader.episodes}
    writers: dict[str, DemoFileWriter] = {}
    finished: list[Path] = []
    try:
        for done, episode in enumerate(reader, start=1):
            target = targets[episode.index]
            if target.name not in writers:
                writer = DemoFileWriter(paths[target.name], target.problem_info, target.env_args, UPRIGHT)
                writers[target.name] = writer.__enter__()
            writers[target.name].add(
                EpisodeRecord(episode.actions, episode.obs, episode.rewards, episode.dones)
            )
            if last[target.name] == episode.index:
                writers.pop(target.name).__exit__(None, None, None)
                finished.append(paths[target.name])
            frames += len(episode.actions)
            if progress is not None:
                progress(done, len(reader.episodes))
    except BaseException as err:
        for writer in writers.values():  # unfinished files: their temp files go, nothing half-written
            writer.__exit__(type(err), err, err.__traceback__)
        for path in finished:  # made by this import (existing files were refused): all or nothing
            path.unlink(missing_ok=True)
            path.with_name(f".{path.name}.lock").unlink(missing_ok=True)
        raise
    return ConversionSummary(sorted(map(str, paths.values())), len(reader.episodes), frames, not_evaluable)


def export_folder(
    data_dir: str | Path,
    out: str | Path,
    fps: float | None = None,
    episodes_per_file: int = 50,
    codec: str = "libx264",
    crf: int = 18,
    pix_fmt: str = "yuv420p",
    progress: Progress | None = None,
) -> ConversionSummary:
    """Write every demo file under ``data_dir`` as one LeRobot v3.0 dataset at ``out`` (the video
    settings as :class:`LeRobotWriter`'s)."""
    data_dir, out = Path(data_dir), Path(out)
    files = sorted(data_dir.rglob(f"*{DEMO_SUFFIX}"))
    if not files:
        raise FileNotFoundError(f"{data_dir}: no *{DEMO_SUFFIX} files to export")
    readers = [DemoReader(path) for path in files]
    benchmarks = {benchmark_of(r.env_args) for r in readers}
    if fps is None:
        known = {FPS[b] for b in benchmarks if b in FPS}
        if len(known) != 1:
            raise ValueError(f"{data_dir}: cannot tell the frame rate of {sorted(benchmarks)}; pass --fps")
        fps = known.pop()
    robot = ROBOT.get(next(iter(benchmarks))) if len(benchmarks) == 1 else None
    total = sum(r.num_episodes for r in readers)
    record, first, done = [], 0, 0
    for reader in readers:
        episodes = [first, first + reader.num_episodes]
        record.append({"name": reader.task, "problem_info": reader.problem_info, "env_args": reader.env_args,
                       "episodes": episodes, "source": str(reader.path)})  # fmt: skip
        first += reader.num_episodes
    with LeRobotWriter(out, fps, robot, episodes_per_file, codec, crf, pix_fmt, provenance=record) as writer:
        for reader in readers:
            for i in range(reader.num_episodes):
                episode = reader.episode(i)
                n = len(episode["actions"])
                dones = np.zeros(n, dtype=np.uint8)
                dones[-1] = 1
                writer.add(
                    LeRobotEpisode(i, reader.language, episode["actions"], episode["obs"],
                                   np.zeros(n, dtype=np.float32), dones)
                )  # fmt: skip
                done += 1
                if progress is not None:
                    progress(done, total)
    return ConversionSummary([str(out)], total, writer.frames)
