"""The one place that decides which way up an image is.

Models always see *upright* images: row 0 is the top of the scene as a person would see it.
Sources differ in what they store:

- LIBERO (robosuite) renders with OpenGL's origin at the bottom left, and LIBERO's HDF5 files keep
  those frames as rendered (``data.attrs["macros_image_convention"] == "opengl"``): a vertical flip
  makes them upright.
- MetaWorld's ``corner`` camera comes out rotated by 180 degrees; our generator makes frames upright
  before writing, and records ``"opencv"`` (robosuite's name for upright).

Data readers and environment wrappers both call :func:`to_upright`, so a dataset frame and a rollout
frame of the same scene are identical.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

ImageConvention = Literal["opencv", "opengl", "rotated180"]
UPRIGHT: ImageConvention = "opencv"
# LIBERO files written before the attribute existed were rendered the OpenGL way.
LIBERO_DEFAULT: ImageConvention = "opengl"
METAWORLD_CORNER: ImageConvention = "rotated180"


def to_upright(frames: np.ndarray, convention: str) -> np.ndarray:
    """Return ``frames`` (``(..., H, W, C)``) turned upright, given the convention they were stored in.

    Args:
        frames: one image ``(H, W, C)`` or a stack ``(N, H, W, C)``.
        convention: ``"opencv"`` (already upright), ``"opengl"`` (upside down: flip rows) or
            ``"rotated180"`` (flip rows and columns).
    """
    if convention == "opencv":
        return frames
    # either flip is its own inverse: the view that makes a write come out upright makes a read so
    return np.ascontiguousarray(upright_view(frames, convention))


def upright_view(out: np.ndarray, convention: str) -> np.ndarray:
    """A view of ``out`` such that frames stored in ``convention`` written into it leave ``out``
    upright: writing is then the only copy (`to_upright` of the frames would be a second).

    Args:
        out: the destination ``(..., H, W, C)``.
        convention: how the frames to be written are stored (see `to_upright`).
    """
    if convention == "opencv":
        return out
    if convention == "opengl":
        return out[..., ::-1, :, :]
    if convention == "rotated180":
        return out[..., ::-1, ::-1, :]
    raise ValueError(f"unknown image convention {convention!r}; expected one of opencv, opengl, rotated180")
