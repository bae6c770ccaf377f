"""Camera streams as mp4, through PyAV (FFmpeg's libraries): evaluation videos, and LeRobotDataset
v3.0's cameras (episodes one after another in a file, read back by timestamp).

Frames are RGB ``(H, W, 3)`` uint8, upright. Writing uses H.264 (``libx264``, yuv420p) by default:
every FFmpeg decodes it, LeRobot's readers included; LeRobot itself records AV1 (``libsvtav1``),
which we read too (``libdav1d``). yuv420p keeps colour at half resolution, so a round trip is
lossy, most at sharp edges of small images: 64-px MetaWorld frames came back 3.9 grey levels off
on average (99th percentile 28) at crf 18, 2.7 (22) even at crf 0; ``yuv444p`` at crf 0 gave 0.18
(99th percentile 1, max 2). The tests hold both bounds.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from types import TracebackType

import av
import numpy as np

from prise.core.atomic_write import atomic_path


class VideoFileError(ValueError):
    """A video file that is missing, unreadable or shorter than asked; the message names it."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path


class VideoWriter:
    """Append frames to one mp4 stream; written to a temp file and renamed on a clean close.

    Args:
        path: the ``.mp4`` to make.
        fps: frames per second (LeRobot's ``info.json`` ``fps``).
        codec: an FFmpeg encoder (``libx264``, ``libsvtav1``, ``mpeg4``).
        crf: constant rate factor; lower is closer to the frames (0 is lossless for x264).
        pix_fmt: ``yuv420p`` (what LeRobot writes and every player shows) or ``yuv444p`` (full-
            resolution colour: with ``crf=0`` within 2 grey levels of the frames).
    """

    def __init__(
        self, path: str | Path, fps: float, codec: str = "libx264", crf: int = 18, pix_fmt: str = "yuv420p"
    ) -> None:
        self.path = Path(path)
        self.fps, self.codec, self.crf, self.pix_fmt = fps, codec, crf, pix_fmt
        self._file = atomic_path(self.path)  # a rename on a clean close; a stale temp is cleared
        self.frames = 0
        self._container: av.container.OutputContainer | None = None
        self._stream: av.video.stream.VideoStream | None = None

    def __enter__(self) -> VideoWriter:
        self.tmp = self._file.__enter__()
        self._container = av.open(str(self.tmp), mode="w", format="mp4")
        return self

    def add(self, frames: np.ndarray) -> float:
        """Append ``(T, H, W, 3)`` frames; returns the timestamp (s) of the first one."""
        assert self._container is not None, "use VideoWriter as a context manager"
        if self._stream is None:
            rate = Fraction(self.fps).limit_denominator(1000)
            self._stream = self._container.add_stream(self.codec, rate=rate)
            self._stream.height, self._stream.width = int(frames.shape[1]), int(frames.shape[2])
            self._stream.pix_fmt = self.pix_fmt
            self._stream.options = {"crf": str(self.crf)}
            self._stream.codec_context.time_base = 1 / rate
        start = self.frames / self.fps
        for frame in frames:
            video_frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            video_frame.pts = self.frames
            for packet in self._stream.encode(video_frame):
                self._container.mux(packet)
            self.frames += 1
        return start

    @property
    def codec_info(self) -> dict[str, object]:
        """LeRobot's ``features[key]["info"]`` for this stream."""
        assert self._stream is not None
        return {
            "video.height": self._stream.height,
            "video.width": self._stream.width,
            "video.codec": self._stream.codec_context.codec.canonical_name,
            "video.pix_fmt": self.pix_fmt,
            "video.is_depth_map": False,
            "video.fps": self.fps,
            "video.channels": 3,
            "has_audio": False,
        }

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        assert self._container is not None
        try:
            if self._stream is not None and exc_type is None:
                for packet in self._stream.encode():
                    self._container.mux(packet)
        except BaseException as err:
            exc_type, exc, tb = type(err), err, err.__traceback__
            raise
        finally:
            self._container.close()
            self._file.__exit__(exc_type, exc, tb)  # the rename, or the temp file removed


class VideoReader:
    """Frames of one mp4 file by timestamp; reading episodes in file order decodes it once.

    Args:
        path: the ``.mp4``.
        fps: the dataset's frames per second (a frame at ``t`` is ``round(t * fps)``).
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path, self.fps = Path(path), fps
        if not self.path.is_file():
            raise VideoFileError(self.path, "missing video file")
        try:
            self._container = av.open(str(self.path))
            self._stream = self._container.streams.video[0]
        except (av.error.FFmpegError, IndexError) as err:
            raise VideoFileError(self.path, f"not a readable video ({err})") from err
        self._frames = self._container.decode(self._stream)
        self._next = 0  # the frame number the decoder yields next

    def read(self, start: float, count: int) -> np.ndarray:
        """``count`` frames from timestamp ``start`` (s): ``(count, H, W, 3)`` uint8."""
        first = int(round(start * self.fps))
        if first < self._next:  # behind the decoder: start again (episodes are usually read in order)
            self._container.seek(0, stream=self._stream)
            self._frames = self._container.decode(self._stream)
            self._next = 0
        out: list[np.ndarray] = []
        try:
            while len(out) < count:
                frame = next(self._frames)
                number = int(round(float(frame.time) * self.fps)) if frame.time is not None else self._next
                self._next = number + 1
                if number >= first:
                    out.append(frame.to_ndarray(format="rgb24"))
        except StopIteration:
            raise VideoFileError(
                self.path, f"holds too few frames: {len(out)} of {count} from t={start:.3f}s (truncated?)"
            ) from None
        except av.error.FFmpegError as err:
            raise VideoFileError(self.path, f"cannot be decoded at t={start:.3f}s ({err})") from err
        return np.stack(out)

    def close(self) -> None:
        self._container.close()
