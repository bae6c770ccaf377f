"""Data-layer throughput, printed as JSON.

- ``state_windows_per_s`` / ``pixel_windows_per_s``: training windows (T=10, K=3) through the
  DataLoader, one worker process, batch 64, images read from HDF5 (not cached);
- ``gen_state_steps_per_s`` / ``gen_pixel_frames_per_s``: scripted MetaWorld generation in one
  process, 84x84 frames with the fast render settings.

Targets (issue: project foundation): >= 5,000 state and >= 1,000 pixel windows/s, >= 35 pixel frames/s.

    python bench/data.py [--out DIR] [--batches 50]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from prise.data.datamodule import DemoDataModule
from prise.metaworld_demos import GenerationConfig, generate

TASKS = ["reach-v3", "drawer-close-v3", "button-press-v3"]


def generation_rate(out: Path, obs: str, demos: int, compression: str = "none") -> float:
    """Recorded steps per second, env creation included (as a user running the generator sees it)."""
    start = time.perf_counter()
    results = generate(TASKS, out, GenerationConfig(demos=demos, obs=obs, compression=compression), workers=1)
    elapsed = time.perf_counter() - start
    return sum(r.steps for r in results) / elapsed


def window_rate(data_dir: Path, batches: int) -> float:
    dm = DemoDataModule(
        data_dir, TASKS, batch_size=64, num_workers=1, val_fraction=0.0, task_embedding="onehot"
    )
    dm.setup()
    loader = dm.train_dataloader()
    it = iter(loader)
    next(it)  # worker start-up is not throughput
    n, start = 0, time.perf_counter()
    for _ in range(batches):
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            batch = next(it)
        n += batch["actions"].shape[0]
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="where to write the generated demos (temp dir if unset)"
    )
    parser.add_argument("--batches", type=int, default=100)
    parser.add_argument(
        "--state-demos", type=int, default=30, help="demos per task for the state measurement"
    )
    parser.add_argument("--pixel-demos", type=int, default=6, help="demos per task for the pixel measurement")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        state_dir, pixel_dir = root / "state", root / "pixels"
        result = {
            "gen_state_steps_per_s": generation_rate(state_dir, "state", args.state_demos),
            "gen_pixel_frames_per_s": generation_rate(pixel_dir, "pixels", args.pixel_demos),
        }
        result["state_windows_per_s"] = window_rate(state_dir, args.batches)
        result["pixel_windows_per_s"] = window_rate(pixel_dir, args.batches)
        # For reference: the same pixel data with lzf-compressed frames (files ~2.2x smaller).
        generation_rate(root / "pixels_lzf", "pixels", args.pixel_demos, compression="lzf")
        result["pixel_windows_per_s_lzf"] = window_rate(root / "pixels_lzf", args.batches)
    print(json.dumps({k: round(v, 1) for k, v in result.items()}, indent=2))


if __name__ == "__main__":
    main()
