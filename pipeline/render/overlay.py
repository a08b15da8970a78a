"""Text drawn into rendered frames (Pillow ImageDraw): the time stamp of each frame."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

OVERLAY_RGB = (255, 255, 255)
"""Colour of the time stamp (on a black box, so it reads on sky and floor alike)."""


@functools.cache
def _font(height: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled font, sized to about 1/16 of the frame height (at least 10 px)."""
    return ImageFont.load_default(size=max(10, height // 16))


def time_label(seconds: float) -> str:
    """``t = 1.23 s`` (two decimals: a 100 Hz rollout's samples stay distinct)."""
    return f"t = {seconds:.2f} s"


def draw_time(frame: NDArray[np.uint8], seconds: float) -> NDArray[np.uint8]:
    """``frame`` (H, W, 3) with :func:`time_label` in white on a black box in its top-left corner (a new array)."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    font = _font(frame.shape[0])
    pad = max(2, frame.shape[0] // 80)
    left, top, right, bottom = draw.textbbox((2 * pad, 2 * pad), time_label(seconds), font=font)
    draw.rectangle((left - pad, top - pad, right + pad, bottom + pad), fill=(0, 0, 0))
    draw.text((2 * pad, 2 * pad), time_label(seconds), fill=OVERLAY_RGB, font=font)
    return np.asarray(image, dtype=np.uint8)
