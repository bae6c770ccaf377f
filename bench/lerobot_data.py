"""Training windows from a LeRobotDataset ``data_dir`` against the demo files it came from, as JSON.

The same generated MetaWorld demos (3 tasks; state, and 84x84 corner frames) are exported to a
LeRobot v3.0 folder (mp4, yuv420p crf 18, LeRobot's default), then read by `DemoDataModule` both
ways: the demo files themselves, and the LeRobot folder as ``data_dir`` (converted once into a
cache of demo files; later runs read the cache). Cells:

- ``{state,pixel}_windows_per_s_{hdf5,lerobot}``: windows (T=10, K=3) per second through the
  DataLoader, one worker, batch 64 (bench/data.py's measure), the median of ``--repeats``
  alternated measurements;
- ``{state,pixel}_first_setup_s``: the first run's conversion into the cache;
- ``pixel_windows_per_s_mp4_seek``: what reading each window straight from the mp4 would give
  (one camera, one process: seek to the keyframe before the window, decode its T+K frames), the
  design not taken (docs/PERFORMANCE.md, "LeRobot conversion").

    python bench/lerobot_data.py [--batches 100] [--repeats 5] [--state-demos 30] [--pixel-demos 6]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from data import TASKS, loader_rate  # noqa: E402
from prise.data.datamodule import DemoDataModule  # noqa: E402
from prise.sources.lerobot.conversion import export_folder  # noqa: E402
from prise.sources.metaworld import GenerationConfig, generate  # noqa: E402

WINDOW = 10 + 3  # T + K frames


def datamodule(data_dir: Path) -> DemoDataModule:
    return DemoDataModule(
        data_dir, TASKS, batch_size=64, num_workers=1, val_fraction=0.0, task_embedding="onehot"
    )


def first_setup_seconds(data_dir: Path) -> float:
    start = time.perf_counter()
    datamodule(data_dir).setup()
    return time.perf_counter() - start


def mp4_seek_rate(video: Path, windows: int, seed: int = 0) -> float:
    """Windows per second decoding each window's frames from ``video`` at a random start."""
    rng = np.random.default_rng(seed)
    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        total = stream.frames or sum(1 for _ in container.decode(stream))
        rate = float(stream.average_rate)
        start = time.perf_counter()
        for first in rng.integers(0, total - WINDOW, windows):
            container.seek(int(first / rate / stream.time_base), stream=stream, backward=True)
            got = 0
            for frame in container.decode(stream):
                if round(float(frame.time) * rate) >= first:
                    frame.to_ndarray(format="rgb24")
                    got += 1
                    if got == WINDOW:
                        break
        return windows / (time.perf_counter() - start)


def measure(root: Path, obs: str, demos: int, batches: int, repeats: int) -> dict[str, float]:
    ours, exported = root / obs, root / f"{obs}_lerobot"
    generate(TASKS, ours, GenerationConfig(demos=demos, obs=obs), workers=1)
    export_folder(ours, exported, episodes_per_file=50)
    name = obs.removesuffix("s")  # the cells say state / pixel
    out: dict[str, float] = {f"{name}_first_setup_s": first_setup_seconds(exported)}
    rates: dict[str, list[float]] = {"hdf5": [], "lerobot": []}
    for _ in range(repeats):  # alternated, so a busy spell of the machine falls on both
        rates["hdf5"].append(loader_rate(datamodule(ours), batches))
        rates["lerobot"].append(loader_rate(datamodule(exported), batches))
    out |= {f"{name}_windows_per_s_{way}": float(np.median(r)) for way, r in rates.items()}
    if obs == "pixels":
        out["pixel_windows_per_s_mp4_seek"] = mp4_seek_rate(sorted(exported.rglob("*.mp4"))[0], 20 * batches)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batches", type=int, default=100, help="batches of 64 per measured rate")
    parser.add_argument("--repeats", type=int, default=5, help="rates measured per way (median kept)")
    parser.add_argument("--state-demos", type=int, default=30, help="state demos per task")
    parser.add_argument("--pixel-demos", type=int, default=6, help="pixel demos per task")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["PRISE_CACHE_DIR"] = str(Path(tmp) / "cache")  # a fresh cache: the first setup converts
        result = measure(Path(tmp), "state", args.state_demos, args.batches, args.repeats)
        result |= measure(Path(tmp), "pixels", args.pixel_demos, args.batches, args.repeats)
    print(json.dumps({k: round(v, 2) for k, v in result.items()}, indent=2))


if __name__ == "__main__":
    main()
