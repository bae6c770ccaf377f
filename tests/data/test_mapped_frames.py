"""Mapped frames are the file's own values; chunked or compressed datasets fall back to h5py, and
`copy_steps` copies any steps as `np.take` would."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from prise.data.demo_reader import DemoReader
from prise.data.mapped_frames import MappedFrames, copy_steps
from tests.conftest import LIBERO_FILE
from tests.data.test_libero_layout import LIBERO_KEYS


def test_a_contiguous_dataset_is_mapped_and_others_are_not(tmp_path: Path) -> None:
    path = tmp_path / "f.hdf5"
    frames = np.random.default_rng(0).integers(0, 255, (9, 4, 4, 3), dtype=np.uint8)
    with h5py.File(path, "w") as f:
        f.create_dataset("plain", data=frames)
        f.create_dataset("chunked", data=frames, chunks=(1, 4, 4, 3))
        f.create_dataset("gzip", data=frames, compression="gzip")
    mapped = MappedFrames(path)
    with h5py.File(path, "r") as f:
        plain = mapped.view("plain", lambda: f)
        assert plain is not None and not plain.flags.writeable
        np.testing.assert_array_equal(plain, frames)
        assert mapped.view("chunked", lambda: f) is None and mapped.view("gzip", lambda: f) is None


@pytest.mark.parametrize("steps", [[0, 0, 0, 1, 2], [3, 4, 5, 6], [5, 6, 8, 8, 8], [2, 1, 0, 7]])
def test_copy_steps_is_take(steps: list[int]) -> None:
    frames = np.arange(9 * 2 * 2).reshape(9, 2, 2)
    idx = np.array(steps)
    whole, block = (np.empty((len(steps), 2, 2), dtype=frames.dtype) for _ in range(2))
    copy_steps(frames, 0, idx, whole[:, ::-1])  # into a flipped view, as the reader writes
    np.testing.assert_array_equal(whole[:, ::-1], frames[idx])
    lo = idx.min()
    copy_steps(frames[lo : idx.max() + 1], lo, idx, block)  # a read block that starts at step lo
    np.testing.assert_array_equal(block, frames[idx])


def test_mapped_and_read_windows_agree(libero_dir: Path, tmp_path: Path) -> None:
    """The same demos with their frames chunked (read through h5py) give the same upright frames."""
    src = libero_dir / "libero_90" / LIBERO_FILE
    chunked = tmp_path / "chunked" / LIBERO_FILE
    chunked.parent.mkdir()
    with h5py.File(src, "r") as f, h5py.File(chunked, "w") as g:
        f.copy("data", g)
        del g["data/demo_2/obs/agentview_rgb"]
        g.create_dataset(
            "data/demo_2/obs/agentview_rgb", data=f["data/demo_2/obs/agentview_rgb"][()], chunks=True
        )
    steps = np.array([0, 0, 1, 2, 3])
    for path in (src, chunked):
        reader = DemoReader(path, obs_keys=LIBERO_KEYS)
        out = np.empty((len(steps), 128, 128, 3), dtype=np.uint8)
        reader.obs_into(2, "agentview", steps, out)
        np.testing.assert_array_equal(out, reader.obs(2, "agentview", steps))
