"""Video files: :func:`write_video` writes RGB frames to ``.mp4`` (imageio-ffmpeg, H.264)
or ``.gif`` (Pillow)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["write_video"]

_GIF_MAX_FPS = 50.0
"""GIF delays are whole centiseconds and browsers slow down delays under 2 cs."""


def _check_frame(frame: NDArray, shape: tuple[int, ...] | None) -> NDArray[np.uint8]:
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"frames must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
    if shape is not None and frame.shape != shape:
        raise ValueError(f"all frames must have one shape: {frame.shape} after {shape}")
    return frame


def write_video(frames: Iterable[NDArray[np.uint8]], path: str | Path, fps: float = 60.0) -> int:
    """Write RGB frames to ``path``; the suffix picks the format.

    ``.mp4``: H.264 (``yuv420p``) through imageio-ffmpeg; frames of odd width or height are
    padded by one edge pixel, since the encoder needs even sizes. ``.gif``: through Pillow,
    looping; GIF delays are whole centiseconds, so above 50 fps every k-th frame is kept
    (k = ceil(fps / 50)) and the GIF plays at ``fps / k``. Pillow merges identical
    consecutive GIF frames into one longer frame (the timing is kept).

    Args:
        frames: ``(H, W, 3)`` uint8 frames of one size; any iterable (frames are streamed).
        path: output file; its folder is created.
        fps: frames per second of ``frames`` (the simulator's 60 by default).

    Returns:
        The number of frames handed to the encoder.

    Raises:
        ValueError: unknown suffix, no frames, bad frame shape or dtype, or fps <= 0.
    """
    import imageio.v2 as iio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"unknown video suffix {path.suffix!r} of {path}; use .mp4 or .gif")
    if not (math.isfinite(fps) and fps > 0.0):
        raise ValueError(f"fps must be positive, got {fps}")
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError("write_video needs at least one frame")
    shape = _check_frame(first, None).shape
    path.parent.mkdir(parents=True, exist_ok=True)
    step = 1
    if suffix == ".gif":
        step = max(1, math.ceil(fps / _GIF_MAX_FPS - 1e-9))
        writer = iio.get_writer(path, mode="I", duration=1000.0 * step / fps, loop=0)
    else:
        writer = iio.get_writer(
            path,
            format="FFMPEG",
            mode="I",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=1,
            ffmpeg_log_level="error",
        )
    pad = ((0, shape[0] % 2), (0, shape[1] % 2), (0, 0)) if suffix == ".mp4" else None
    written = 0
    try:
        for k, frame in enumerate(itertools.chain([first], frames)):
            frame = _check_frame(frame, shape)
            if k % step:
                continue
            if pad is not None and (pad[0][1] or pad[1][1]):
                frame = np.pad(frame, pad, mode="edge")
            writer.append_data(frame)
            written += 1
    finally:
        writer.close()
    return written
