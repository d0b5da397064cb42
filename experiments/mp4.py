"""MP4 files written frame by frame, atomically: H.264 through imageio-ffmpeg, or OpenCV's mp4v.

H.264 (4:2:0) plays in browsers and every player; imageio-ffmpeg brings its own ffmpeg with
libx264 (``pip install 'brickpile[video]'``). OpenCV's MPEG-4 part 2 (``mp4v``) needs nothing
beyond opencv-python-headless, but browsers and QuickTime do not play it. OpenCV's own writer
cannot make H.264 here (opencv-python-headless 5.1: ``avc1`` and ``H264`` writers fail to open).
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

CODECS = ("auto", "h264", "mp4v")
"""Encoders :func:`mp4_writer` offers (see there)."""


def h264_available() -> bool:
    """Whether imageio-ffmpeg (with its own ffmpeg and libx264) is installed."""
    return importlib.util.find_spec("imageio_ffmpeg") is not None


@contextmanager
def mp4_writer(
    path: Path, fps: float, size: tuple[int, int], codec: str = "auto"
) -> Iterator[Callable[[np.ndarray], None]]:
    """Yields ``write(rgb_frame)``; the file appears at ``path`` only when writing finished.

    Args:
        path: The MP4 file.
        fps: Frames per second.
        size: (height, width) of every frame; both even (H.264's 4:2:0 colour needs it).
        codec: ``"h264"`` (imageio-ffmpeg's ffmpeg: plays in browsers and every player),
            ``"mp4v"`` (OpenCV's MPEG-4 part 2: no extra package, but browsers and QuickTime
            do not play it) or ``"auto"`` (H.264 when imageio-ffmpeg is installed).

    Raises:
        ValueError: For an unknown or unavailable codec, odd sizes, or a writer that cannot
            open ``path``.
    """
    if codec not in CODECS:
        raise ValueError(f"codec {codec!r} is not one of {', '.join(CODECS)}")
    if codec == "auto":
        codec = "h264" if h264_available() else "mp4v"
    height, width = size
    if height % 2 or width % 2:
        raise ValueError(f"frame size {width}x{height} must be even")
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    if codec == "h264":
        if not h264_available():
            raise ValueError("codec 'h264' needs imageio-ffmpeg: pip install 'brickpile[video]'")
        import imageio_ffmpeg

        sink = imageio_ffmpeg.write_frames(
            str(tmp),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            ffmpeg_log_level="error",
        )
        sink.send(None)
        send, close = sink.send, sink.close
    else:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not writer.isOpened():
            raise ValueError(f"OpenCV cannot write an mp4v video at {tmp}")

        def send(frame: np.ndarray) -> None:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))

        close = writer.release

    def write(frame: np.ndarray) -> None:
        if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
            raise ValueError(
                f"frame of shape {frame.shape} {frame.dtype}, the video is {(height, width, 3)}"
                " uint8"
            )
        send(np.ascontiguousarray(frame))

    try:
        yield write
    except BaseException:
        close()
        tmp.unlink(missing_ok=True)
        raise
    close()
    os.replace(tmp, path)
