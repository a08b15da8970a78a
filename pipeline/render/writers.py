"""Video writers: H.264 MP4 through imageio-ffmpeg, animated GIF through Pillow, each written atomically."""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from pipeline.errors import InputError
from pipeline.render.backend import RenderError

VideoFormat = Literal["auto", "mp4", "gif"]


class Writer(Protocol):
    """A video being written: frames appended in order, the file complete after :meth:`close`."""

    def append(self, frame: NDArray[np.uint8]) -> None: ...

    def close(self) -> None: ...


def ffmpeg_exe() -> str | None:
    """The ffmpeg that imageio-ffmpeg would run (``IMAGEIO_FFMPEG_EXE`` first), or None if there is none."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        exe = str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:
        return None
    return exe if os.path.isfile(exe) and os.access(exe, os.X_OK) else None


class Mp4Writer:
    """H.264 MP4 through imageio-ffmpeg (yuv420p, CRF 20, fast start), streamed frame by frame."""

    def __init__(self, path: Path, fps: float) -> None:
        import imageio.v2 as iio

        self._writer = iio.get_writer(
            str(path), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p", quality=None,
            macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"])

    def append(self, frame: NDArray[np.uint8]) -> None:
        self._writer.append_data(frame)

    def close(self) -> None:
        self._writer.close()


class GifWriter:
    """Animated GIF through Pillow (adaptive 256-colour palette, looping), kept in memory until closed."""

    def __init__(self, path: Path, fps: float) -> None:
        self._path = path
        self._duration_ms = max(20, round(100.0 / fps) * 10)  # GIF delays are centiseconds; < 20 ms is clamped
        self._frames: list[Any] = []

    def append(self, frame: NDArray[np.uint8]) -> None:
        from PIL import Image

        self._frames.append(Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE, colors=256))

    def close(self) -> None:
        first, *rest = self._frames
        first.save(self._path, format="GIF", save_all=True, append_images=rest, duration=self._duration_ms, loop=0)
        self._frames = []


@contextmanager
def atomic_writer(path: Path, video_format: Literal["mp4", "gif"], fps: float) -> Iterator[Writer]:
    """A writer to a temporary file beside ``path``, moved onto ``path`` (os.replace) once complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".part.{video_format}", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        writer: Writer = Mp4Writer(tmp, fps) if video_format == "mp4" else GifWriter(tmp, fps)
        try:
            yield writer
        finally:
            writer.close()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def resolve_format(path: Path, video_format: VideoFormat) -> tuple[Literal["mp4", "gif"], Path]:
    """The format and file to write: GIF when asked or for a ``.gif`` path (suffix made ``.gif``); else MP4
    when ffmpeg exists; ``mp4`` without ffmpeg is a RenderError, ``auto`` falls back to a GIF with a warning."""
    if video_format not in ("auto", "mp4", "gif"):
        raise InputError(f"video_format is {video_format!r}; expected 'auto', 'mp4' or 'gif'",
                         video_format=video_format)
    if video_format == "gif" or (video_format == "auto" and path.suffix.lower() == ".gif"):
        return "gif", path if path.suffix.lower() == ".gif" else path.with_suffix(".gif")
    if ffmpeg_exe() is not None:
        return "mp4", path
    if video_format == "mp4":
        raise RenderError("MP4 needs ffmpeg, which was not found: pip install imageio imageio-ffmpeg (it ships an "
                          "ffmpeg binary), or set IMAGEIO_FFMPEG_EXE; or ask for video_format='gif'")
    gif = path.with_suffix(".gif")
    warnings.warn(f"ffmpeg not found (pip install imageio imageio-ffmpeg): writing an animated GIF {gif} instead "
                  f"of {path}", RuntimeWarning, stacklevel=3)
    return "gif", gif

