"""Data-layer throughput, printed as JSON.

- ``state_windows_per_s`` / ``pixel_windows_per_s``: training windows (T=10, K=3) through the
  DataLoader, one worker process, batch 64, images read from HDF5 (not cached);
- ``gen_state_steps_per_s`` / ``gen_pixel_frames_per_s``: scripted MetaWorld generation in one
  process, 84x84 frames with the fast render settings.

- ``libero_windows_per_s_{1,2}_workers`` (``--libero``): LIBERO-layout files as LIBERO writes
  them (two 128x128 cameras stored upside down, uncompressed; 9-d proprio, 7-d actions), the
  observation keys of configs/libero/data.yaml, T=10, K=3, batch 64, read from the page cache
  (``cache_images`` off) or from decoded frames in memory (``_cached``).

Targets (issue: project foundation): >= 5,000 state and >= 1,000 pixel windows/s, >= 35 pixel
frames/s; LIBERO (issue 14): >= 1,000 windows/s on 2 cores.

    python bench/data.py [--out DIR] [--batches 50] [--libero | --only-libero]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from prise.data.datamodule import DemoDataModule
from prise.sources.metaworld import GenerationConfig, generate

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
    return loader_rate(dm, batches)


def loader_rate(dm: DemoDataModule, batches: int) -> float:
    """Training windows per second through ``dm``'s DataLoader, worker start-up excluded."""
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


LIBERO_TASKS = ["KITCHEN_SCENE3_turn_on_the_stove", "KITCHEN_SCENE10_close_the_top_drawer_of_the_cabinet"]
LIBERO_KEYS = {
    "agentview_rgb": "agentview_rgb",
    "eye_in_hand_rgb": "eye_in_hand_rgb",
    "proprio": ["gripper_states", "joint_states"],
}


def write_libero_layout(folder: Path, demos: int, steps: int) -> int:
    """LIBERO-90-layout files (``data/demo_i/obs/...``, OpenGL-flipped frames, no compression, as
    LIBERO's create_dataset.py writes them); returns the bytes written."""
    rng = np.random.default_rng(0)
    folder.mkdir(parents=True, exist_ok=True)
    for task in LIBERO_TASKS:
        with h5py.File(folder / f"{task}_demo.hdf5", "w") as f:
            grp = f.create_group("data")
            grp.attrs["problem_info"] = json.dumps({"language_instruction": task.lower().replace("_", " ")})
            grp.attrs["env_args"] = json.dumps({"type": 1, "env_kwargs": {"camera_heights": 128}})
            grp.attrs["macros_image_convention"] = "opengl"
            for d in range(demos):
                ep = grp.create_group(f"demo_{d}")
                obs = ep.create_group("obs")
                for cam in ("agentview_rgb", "eye_in_hand_rgb"):
                    obs.create_dataset(cam, data=rng.integers(0, 255, (steps, 128, 128, 3), dtype=np.uint8))
                obs.create_dataset("gripper_states", data=rng.normal(size=(steps, 2)))
                obs.create_dataset("joint_states", data=rng.normal(size=(steps, 7)))
                ep.create_dataset("actions", data=rng.uniform(-1, 1, (steps, 7)))
                ep.attrs["num_samples"] = steps
            grp.attrs["num_demos"] = demos
    return sum(p.stat().st_size for p in folder.glob("*.hdf5"))


def libero_window_rate(folder: Path, batches: int, workers: int, cache_images: bool) -> float:
    dm = DemoDataModule(
        folder.parent,
        [folder.name],
        obs_keys=LIBERO_KEYS,
        batch_size=64,
        num_workers=workers,
        val_fraction=0.0,
        task_embedding="onehot",
        cache_images=cache_images,
    )
    return loader_rate(dm, batches)


def libero_cells(root: Path, batches: int, demos: int = 10, steps: int = 150) -> dict[str, float]:
    folder = root / "libero" / "libero_90"
    size = write_libero_layout(folder, demos, steps)
    for path in folder.glob("*.hdf5"):  # read once: measure from the page cache
        path.read_bytes()
    out = {"libero_file_bytes_per_step": size / (len(LIBERO_TASKS) * demos * steps)}
    for workers in (1, 2):
        out[f"libero_windows_per_s_{workers}_workers"] = libero_window_rate(folder, batches, workers, False)
        out[f"libero_windows_per_s_{workers}_workers_cached"] = libero_window_rate(
            folder, batches, workers, True
        )
    return out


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
    parser.add_argument("--libero", action="store_true", help="also measure the LIBERO cells")
    parser.add_argument("--only-libero", action="store_true", help="measure only the LIBERO cells")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        if args.only_libero:
            print(json.dumps({k: round(v, 1) for k, v in libero_cells(root, args.batches).items()}, indent=2))
            return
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
        if args.libero:
            result |= libero_cells(root, args.batches)
    print(json.dumps({k: round(v, 1) for k, v in result.items()}, indent=2))


if __name__ == "__main__":
    main()
