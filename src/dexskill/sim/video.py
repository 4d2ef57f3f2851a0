"""MP4 output: RGB frames streamed into an H.264 file."""

from __future__ import annotations

import math
from pathlib import Path
from types import TracebackType
from typing import Any

import imageio
import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.sim.tactile_maps import MACRO_BLOCK_PX


class VideoWriter:
    """Streams RGB frames (H, W, 3) uint8 into an H.264 MP4 at ``fps`` [frames/s].

    Frames go to the encoder as they arrive; none are kept. Every frame must
    have the size of the first, and H and W must be multiples of 16 (the
    composite from `SceneRenderer.render` always is). Use as a context manager,
    or call `close` to finish the file.

    Args:
        path: the video file, ending in ``.mp4``, in a directory that exists.
        fps: frames per second, a finite number > 0.

    Raises:
        ConfigError: a path or fps outside those bounds.
    """

    def __init__(self, path: str | Path, *, fps: float = 30.0) -> None:
        if not isinstance(path, str | Path) or not str(path):
            raise ConfigError(f"path must be a file path ending in .mp4, got {path!r}")
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ConfigError(f"path must end in .mp4, got {str(path)!r}")
        if not path.parent.is_dir():
            raise ConfigError(f"directory {str(path.parent)!r} of the video path does not exist")
        if path.is_dir():
            raise ConfigError(f"path {str(path)!r} is a directory; give a file name ending in .mp4")
        if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
            raise ConfigError(f"fps must be a finite number > 0 [frames/s], got {fps!r}")
        self._path = path
        self._fps = float(fps)
        self._n_frames = 0
        self._shape: tuple[int, ...] | None = None
        self._writer: Any = imageio.get_writer(
            str(path),
            format="FFMPEG",
            mode="I",
            fps=self._fps,
            codec="libx264",
            macro_block_size=MACRO_BLOCK_PX,
        )
        self._closed = False

    @property
    def path(self) -> Path:
        """The video file."""
        return self._path

    @property
    def fps(self) -> float:
        """Frames per second."""
        return self._fps

    @property
    def n_frames(self) -> int:
        """Frames appended so far."""
        return self._n_frames

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def append(self, image: np.ndarray) -> None:
        """Encode one frame.

        Args:
            image: the frame (H, W, 3) uint8 RGB, H and W multiples of 16, the first
                frame's size.

        Raises:
            ConfigError: after `close`, or a frame of another shape or dtype.
        """
        if self._closed:
            raise ConfigError(f"append() called after close() on the video {str(self._path)!r}")
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise ConfigError(
                f"a video frame must be (H, W, 3) uint8 RGB, got shape {arr.shape} dtype {arr.dtype}"
            )
        h, w = arr.shape[:2]
        if h % MACRO_BLOCK_PX or w % MACRO_BLOCK_PX or h == 0 or w == 0:
            raise ConfigError(
                f"video frame height and width must be multiples of {MACRO_BLOCK_PX}, got {h}×{w}"
            )
        if self._shape is None:
            self._shape = arr.shape
        elif arr.shape != self._shape:
            raise ConfigError(
                f"every video frame must have the first frame's shape {self._shape}, got {arr.shape}"
            )
        self._writer.append_data(np.ascontiguousarray(arr))
        self._n_frames += 1

    def close(self) -> None:
        """Finish and close the file. Safe to call more than once."""
        if not self._closed:
            self._closed = True
            self._writer.close()
