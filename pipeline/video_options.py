"""The checks of a stage's video options (``video_width``, ``video_height``, ``video_fps``), in one place.

Kept apart from :mod:`pipeline.render` so that parsing a config never imports the renderer and what it needs.
"""

from __future__ import annotations

import math

from pipeline.errors import ConfigError


def check_video_options(table: str, width: object, height: object, fps: float) -> None:
    """Refuse a video size that is not an even number of pixels in [16, 4096] or a frame rate that is not > 0."""
    for key, size in (("video_width", width), ("video_height", height)):
        if not (isinstance(size, int) and 16 <= size <= 4096 and size % 2 == 0):
            raise ConfigError(f"[{table}] {key} = {size!r}; it must be an even number of pixels from 16 to "
                              "4096 (H.264 needs even sizes)", key=key, value=size)
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"[{table}] video_fps = {fps}; it must be a positive frame rate [Hz]", key="video_fps",
                          value=fps)
