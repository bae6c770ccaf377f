"""LeRobotDataset in and out: our export imports back to the same demos, a v3.0 folder written here by
hand (not by our writer) and a v2.1 folder import with the right episode boundaries, and malformed
sets fail naming the file (docs/RELIABILITY.md)."""

from __future__ import annotations

import json
import shutil
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from prise.cli.data import main as prise_data
from prise.data.demo_reader import DemoReader
from prise.sources.lerobot.conversion import export_folder, import_dataset
from prise.sources.lerobot.layout import VIDEO_PATH_V21


def _episodes(path: Path) -> list[dict]:
    reader = DemoReader(path)
    return [reader.episode(i) for i in range(reader.num_episodes)]


@pytest.mark.parametrize(
    ("video", "mean_bound", "max_bound"),
    [({}, 6.0, 255), ({"crf": 0, "pix_fmt": "yuv444p"}, 0.5, 4)],
    ids=["yuv420p_crf18", "yuv444p_crf0"],
)
def test_an_export_imports_back_to_the_same_demos(
    state_data: Path, pixel_data: Path, tmp_path: Path, video: dict, mean_bound: float, max_bound: int
) -> None:
    for source in (state_data, pixel_data):
        exported = tmp_path / f"{source.name}_lerobot"
        summary = export_folder(source, exported, episodes_per_file=2, **video)
        info = json.loads((exported / "meta" / "info.json").read_text())
        assert info["codebase_version"] == "v3.0" and info["total_episodes"] == summary.episodes
        assert (exported / "data" / "chunk-000" / "file-001.parquet").is_file()  # 2 episodes a file
        back = import_dataset(exported, tmp_path / f"{source.name}_back")
        assert back.episodes == summary.episodes and back.frames == summary.frames
        for path in map(Path, back.written):
            original = DemoReader(source / path.name)
            imported = DemoReader(path)
            assert imported.problem_info == original.problem_info
            assert {k: v for k, v in imported.env_args.items() if k != "lerobot_import"} == original.env_args
            for a, b in zip(_episodes(path), _episodes(source / path.name), strict=True):
                assert np.array_equal(a["actions"], b["actions"])
                assert a["obs"].keys() == b["obs"].keys()
                for key, frames in b["obs"].items():
                    if frames.dtype != np.uint8:
                        assert np.array_equal(a["obs"][key], frames), key  # low-dim: exact
                        continue
                    error = np.abs(a["obs"][key].astype(int) - frames)
                    assert error.mean() < mean_bound and error.max() <= max_bound, (error.mean(), error.max())


def _encode(path: Path, frames: np.ndarray, fps: int) -> None:
    """An mp4 the way a recorder would make it (PyAV directly, not our VideoWriter)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=Fraction(fps))
        stream.height, stream.width, stream.pix_fmt = frames.shape[1], frames.shape[2], "yuv444p"
        stream.options = {"crf": "0"}
        for i, frame in enumerate(frames):
            video_frame = av.VideoFrame.from_ndarray(frame, format="rgb24")
            video_frame.pts = i
            container.mux(stream.encode(video_frame))
        container.mux(stream.encode())


def _frames(episode: int, n: int, shade: int) -> np.ndarray:
    return (
        np.full((n, 16, 16, 3), 40 * episode + shade, dtype=np.uint8)
        + np.arange(n, dtype=np.uint8)[:, None, None, None]
    )


FPS, LENGTHS = 10, [5, 7, 4]  # episode 0 and 1: reach-v3, in data file 0; episode 2: its own task, file 1
TASKS = ["reach-v3", "fold the towel"]


def _features() -> dict:
    video = {"dtype": "video", "shape": [16, 16, 3], "names": ["height", "width", "channels"]}
    return {
        "action": {"dtype": "float32", "shape": [4], "names": None},
        "observation.state": {"dtype": "float32", "shape": [3], "names": None},
        "observation.images.front": video,
        "observation.images.wrist": video,
        **{
            k: {"dtype": "int64", "shape": [1], "names": None}
            for k in ("frame_index", "episode_index", "index", "task_index")
        },
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    }


def _rows(episode: int, start: int) -> dict:
    n, task = LENGTHS[episode], 0 if episode < 2 else 1
    action = np.arange(n * 4, dtype=np.float32).reshape(n, 4) + 100 * episode
    state = np.arange(n * 3, dtype=np.float32).reshape(n, 3) - 100 * episode
    return {
        "action": pa.FixedSizeListArray.from_arrays(pa.array(action.ravel()), 4),
        "observation.state": pa.array(list(state)),  # a variable-size list column, as older writers did
        "timestamp": pa.array(np.arange(n, dtype=np.float32) / FPS), "frame_index": pa.array(np.arange(n)),
        "episode_index": pa.array([episode] * n), "index": pa.array(np.arange(start, start + n)),
        "task_index": pa.array([task] * n),
    }  # fmt: skip


def _write_v30(root: Path, tasks: list[str] = TASKS) -> None:
    """A v3.0 set by hand: 2 cameras, episodes 0-1 sharing data and video files, a task table."""
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    info = {"codebase_version": "v3.0", "fps": FPS, "features": _features(), "chunks_size": 1000,
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"}  # fmt: skip
    (root / "meta" / "info.json").write_text(json.dumps(info))
    pq.write_table(pa.table({"task_index": [0, 1], "task": tasks}), root / "meta" / "tasks.parquet")
    episodes, start, files = [], 0, [[0, 1], [2]]
    for file_index, members in enumerate(files):
        tables = []
        for camera, shade in (("front", 0), ("wrist", 7)):
            frames = np.concatenate([_frames(e, LENGTHS[e], shade) for e in members])
            _encode(
                root / f"videos/observation.images.{camera}/chunk-000/file-{file_index:03d}.mp4", frames, FPS
            )
        offset = 0.0
        for e in members:
            tables.append(pa.table(_rows(e, start)))
            row = {"episode_index": e, "tasks": [tasks[0 if e < 2 else 1]], "length": LENGTHS[e],
                   "data/chunk_index": 0, "data/file_index": file_index,
                   "dataset_from_index": start, "dataset_to_index": start + LENGTHS[e]}  # fmt: skip
            for camera in ("front", "wrist"):
                key = f"videos/observation.images.{camera}"
                end = offset + LENGTHS[e] / FPS
                row |= {f"{key}/chunk_index": 0, f"{key}/file_index": file_index,
                        f"{key}/from_timestamp": offset, f"{key}/to_timestamp": end}  # fmt: skip
            episodes.append(row)
            offset += LENGTHS[e] / FPS
            start += LENGTHS[e]
        (root / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.concat_tables(tables), root / f"data/chunk-000/file-{file_index:03d}.parquet")
    pq.write_table(pa.Table.from_pylist(episodes), root / "meta/episodes/chunk-000/file-000.parquet")


def _write_v21(root: Path) -> None:
    """The same episodes in v2.1: one parquet and one mp4 per episode, JSON-lines metadata."""
    (root / "meta").mkdir(parents=True)
    info = {"codebase_version": "v2.1", "fps": FPS, "features": _features(), "chunks_size": 1000,
            "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
            "video_path": VIDEO_PATH_V21}  # fmt: skip
    (root / "meta" / "info.json").write_text(json.dumps(info))
    (root / "meta" / "tasks.jsonl").write_text(
        "".join(json.dumps({"task_index": i, "task": t}) + "\n" for i, t in enumerate(TASKS))
    )
    lines, start = [], 0
    for e, n in enumerate(LENGTHS):
        lines.append(
            json.dumps({"episode_index": e, "tasks": [TASKS[0 if e < 2 else 1]], "length": n}) + "\n"
        )
        (root / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(_rows(e, start)), root / f"data/chunk-000/episode_{e:06d}.parquet")
        for camera, shade in (("front", 0), ("wrist", 7)):
            _encode(
                root / f"videos/chunk-000/observation.images.{camera}/episode_{e:06d}.mp4",
                _frames(e, n, shade),
                FPS,
            )
        start += n
    (root / "meta" / "episodes.jsonl").write_text("".join(lines))


@pytest.mark.parametrize("write", [_write_v30, _write_v21], ids=["v3.0", "v2.1"])
def test_a_foreign_set_imports_with_its_episode_boundaries(
    write, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    write(tmp_path / "set")
    summary = import_dataset(tmp_path / "set", tmp_path / "out")
    assert summary.not_evaluable == ["fold_the_towel"]
    said = capsys.readouterr().err
    assert "prise: warning: task 'fold_the_towel'" in said  # trains, no rollouts
    # reach-v3 is ours, but this set's 3-d state and cameras are not what our MetaWorld env gives
    assert "observations ['state (3,)', 'front', 'wrist'] are not ones our metaworld environment" in said
    reach, towel = (
        DemoReader(tmp_path / "out" / "reach-v3_demo.hdf5"),
        DemoReader(tmp_path / "out" / "fold_the_towel_demo.hdf5"),
    )
    assert reach.env_args["type"] == "metaworld" and reach.env_args["env_name"] == "reach-v3"
    assert towel.language == "fold the towel"
    assert list(reach.lengths) == LENGTHS[:2] and list(towel.lengths) == LENGTHS[2:]
    for reader, episodes in ((reach, [0, 1]), (towel, [2])):
        for i, e in enumerate(episodes):
            got = reader.episode(i)
            n = LENGTHS[e]
            assert np.array_equal(got["actions"], np.arange(n * 4, dtype=np.float32).reshape(n, 4) + 100 * e)
            assert np.array_equal(
                got["obs"]["state"], np.arange(n * 3, dtype=np.float32).reshape(n, 3) - 100 * e
            )
            for camera, shade in (("front", 0), ("wrist", 7)):  # each episode's own frames, none shifted
                assert np.abs(got["obs"][camera].astype(int) - _frames(e, n, shade)).max() <= 2


def _import_fails(src: Path, out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    code = prise_data(["lerobot", "import", str(src), "--out", str(out)])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 1 and last.startswith("prise: error: "), last
    assert not out.exists() or not list(out.iterdir())  # nothing half-written
    return last


def test_malformed_sets_fail_naming_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good"
    _write_v30(good)
    missing = tmp_path / "missing"
    shutil.copytree(good, missing)
    (missing / "meta" / "info.json").unlink()
    assert f"{missing / 'meta' / 'info.json'}: missing" in _import_fails(missing, tmp_path / "o1", capsys)

    narrow = tmp_path / "narrow"  # a parquet whose action column disagrees with the declared features
    shutil.copytree(good, narrow)
    data = narrow / "data" / "chunk-000" / "file-001.parquet"
    table = pq.read_table(data)
    action = pa.FixedSizeListArray.from_arrays(pa.array(np.zeros(len(table) * 3, dtype=np.float32)), 3)
    pq.write_table(table.set_column(table.column_names.index("action"), "action", action), data)
    last = _import_fails(narrow, tmp_path / "o2", capsys)
    assert f"{data} [action]: 3 value(s) per row; meta/info.json declares shape [4]" in last

    truncated = tmp_path / "truncated"
    shutil.copytree(good, truncated)
    video = truncated / "videos" / "observation.images.wrist" / "chunk-000" / "file-000.mp4"
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 3])
    assert str(video) in _import_fails(truncated, tmp_path / "o3", capsys)


def test_an_existing_demo_file_or_dataset_is_never_replaced(
    state_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "exported"
    assert prise_data(["lerobot", "export", str(state_data), "--out", str(out)]) == 0
    before = (out / "meta" / "info.json").read_bytes()
    assert prise_data(["lerobot", "export", str(state_data), "--out", str(out)]) == 1
    assert f"{out}: exists" in capsys.readouterr().err.strip().splitlines()[-1]
    assert (out / "meta" / "info.json").read_bytes() == before
    mine = tmp_path / "mine"
    mine.mkdir()
    first = sorted(state_data.glob("*_demo.hdf5"))[0].name
    (mine / first).write_bytes(b"my own file")
    assert prise_data(["lerobot", "import", str(out), "--out", str(mine)]) == 1
    assert f"{mine / first}: exists" in capsys.readouterr().err.strip().splitlines()[-1]
    assert (mine / first).read_bytes() == b"my own file" and len(list(mine.iterdir())) == 1


def test_a_libero_instruction_maps_to_its_libero_task(tmp_path: Path) -> None:
    instruction = "put both the alphabet soup and the tomato sauce in the basket"
    _write_v30(tmp_path / "set", ["reach-v3", instruction])
    summary = import_dataset(tmp_path / "set", tmp_path / "out")
    name = "LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket"
    assert summary.not_evaluable == []
    reader = DemoReader(tmp_path / "out" / f"{name}_demo.hdf5")
    assert reader.env_args["type"] == "libero" and reader.language == instruction
    assert reader.env_args["env_kwargs"] == {"camera_heights": 16}  # the set's frames


def test_lerobot_metaworld_texts_map_to_their_tasks_unless_ambiguous(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_v30(tmp_path / "set", ["Grasp the cover and close the box with it", "Push the puck to a goal"])
    summary = import_dataset(tmp_path / "set", tmp_path / "out")
    box = DemoReader(tmp_path / "out" / "box-close-v3_demo.hdf5")  # LeRobot's text for box-close-v3
    assert box.env_args["type"] == "metaworld" and box.env_args["env_name"] == "box-close-v3"
    assert summary.not_evaluable == ["Push_the_puck_to_a_goal"]  # push-v3 or push-back-v3?
    assert "names MetaWorld's push-back-v3 and push-v3 alike" in capsys.readouterr().err


def test_a_metaworld_set_not_made_by_us_rolls_out_after_import(state_data: Path, tmp_path: Path) -> None:
    from prise.envs.factory import make_env

    exported = tmp_path / "lerobot"
    export_folder(state_data, exported)
    (exported / "meta" / "prise.json").unlink()  # as another tool would write it: no record of ours
    summary = import_dataset(exported, tmp_path / "out")
    assert summary.not_evaluable == []
    for path in map(Path, summary.written):
        reader = DemoReader(path)
        assert reader.env_args["type"] == "metaworld" and reader.env_args["env_name"] == reader.task
        env = make_env(reader.task, reader.env_args, seed=0)  # the env our rollouts build from the file
        try:
            obs = env.reset(variation=0)
        finally:
            env.close()
        for key in reader.obs_keys:  # every observation the policy trains on, as the env gives it
            assert obs[key].shape == reader.obs(0, key, np.array([0]))[0].shape, key
