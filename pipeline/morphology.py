"""Binary closing and opening of 1-D boolean runs in numpy, equal to :func:`scipy.ndimage.binary_closing` and
:func:`scipy.ndimage.binary_opening` with a structure of ``width`` ones, ``border_value=0`` and the default origin
(the stance detection's use, :mod:`plugins.riley.feet`), element for element.

They exist so that a retarget needs no ``scipy.ndimage``, whose import rewrites some hundred docstrings (about
0.1 CPU s per process: issue #24's batch start-up). scipy's window of ``width`` ones sits at ``i - width // 2``
... ``i + (width - 1) // 2`` for the erosion; the dilation uses the reflected window, ``i - (width - 1) // 2`` ...
``i + width // 2``; outside the array counts as false for both.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Mask = NDArray[np.bool_]


def _window_count(x: Mask, before: int, after: int) -> NDArray[np.int64]:
    """Per element, how many of ``x[i - before .. i + after]`` are true (outside the array: false)."""
    n = len(x)
    sums = np.concatenate(([0], np.cumsum(x, dtype=np.int64)))
    lo = np.clip(np.arange(n) - before, 0, n)
    hi = np.clip(np.arange(n) + after + 1, 0, n)
    return np.asarray(sums[hi] - sums[lo])


def _check(x: ArrayLike, width: int) -> Mask:
    arr = np.asarray(x, dtype=bool)
    if arr.ndim != 1:
        raise ValueError(f"a 1-D mask is needed, got shape {arr.shape}")
    if width < 1:
        raise ValueError(f"the structure needs at least one element, got width {width}")
    return arr


def binary_erosion(x: ArrayLike, width: int) -> Mask:
    """True where all of the ``width`` elements of scipy's erosion window are true."""
    arr = _check(x, width)
    return np.asarray(_window_count(arr, width // 2, (width - 1) // 2) == width)


def binary_dilation(x: ArrayLike, width: int) -> Mask:
    """True where any of the ``width`` elements of scipy's (reflected) dilation window is true."""
    arr = _check(x, width)
    return np.asarray(_window_count(arr, (width - 1) // 2, width // 2) > 0)


def binary_closing(x: ArrayLike, width: int) -> Mask:
    """The dilation, then the erosion (``scipy.ndimage.binary_closing(x, np.ones(width, bool), border_value=0)``):
    gaps shorter than ``width`` closed, runs touching the ends eroded there."""
    return binary_erosion(binary_dilation(x, width), width)


def binary_opening(x: ArrayLike, width: int) -> Mask:
    """The erosion, then the dilation (``scipy.ndimage.binary_opening(x, np.ones(width, bool))``): runs shorter than
    ``width`` removed."""
    return binary_dilation(binary_erosion(x, width), width)


__all__ = ["binary_closing", "binary_dilation", "binary_erosion", "binary_opening"]
