"""Support polygon: convex hull of the soles in contact, and the ZMP's signed distance inside it."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec = NDArray[np.float64]


Hull = list[tuple[float, float]]


def hull_of(points: list[list[float]] | list[tuple[float, float]]) -> Hull:
    """Counter-clockwise convex hull of 2-D ``points`` on Python floats (Andrew's monotone chain), starting at the
    lexicographically smallest point; collinear and repeated points are dropped.

    The scan runs on Python floats (the same IEEE double arithmetic as numpy's, a few times faster for the
    handful of sole corners it gets per call); :func:`convex_hull` is the array form.
    """
    pts = sorted(set(map(tuple, points)))
    if len(pts) <= 2:
        return [(p[0], p[1]) for p in pts]

    def cross(o: tuple[float, ...], a: tuple[float, ...], b: tuple[float, ...]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: Hull = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append((p[0], p[1]))
    upper: Hull = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append((p[0], p[1]))
    return lower[:-1] + upper[:-1]


def convex_hull(points: ArrayLike) -> Vec:
    """:func:`hull_of` of 2-D points given as an array: the (H, 2) counter-clockwise hull."""
    return np.array(hull_of(np.asarray(points, dtype=float).reshape(-1, 2).tolist()), dtype=float).reshape(-1, 2)


def distance_inside(px: float, py: float, hull: Hull) -> float:
    """Distance [m] from the point (``px``, ``py``) to the boundary of the CCW convex polygon ``hull`` (vertices as
    from :func:`hull_of`), on Python floats; > 0 inside, NaN for a NaN point or an empty hull."""
    if not hull or not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    if len(hull) == 1:
        dx, dy = px - hull[0][0], py - hull[0][1]
        return -math.sqrt(dx * dx + dy * dy)
    dist = math.inf
    inside = True
    for (ax, ay), (bx, by) in zip(hull, hull[1:] + hull[:1], strict=True):
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        t = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
        dx, dy = px - (ax + t * ex), py - (ay + t * ey)
        dist = min(dist, math.sqrt(dx * dx + dy * dy))
        inside = inside and ex * ry - ey * rx >= 0
    if len(hull) < 3:
        return -dist
    return dist if inside else -dist


def signed_distance(point: ArrayLike, hull: ArrayLike) -> float:
    """:func:`distance_inside` of an array ``point`` (2,) and ``hull`` (H, 2): distance [m] to the boundary of the
    CCW convex polygon, > 0 inside; NaN when the point is NaN or the hull is empty."""
    px, py = (float(v) for v in np.asarray(point, dtype=float).reshape(2))
    h = [(a, b) for a, b in np.asarray(hull, dtype=float).reshape(-1, 2).tolist()]
    return float(distance_inside(px, py, h))


def sole_corners(position: ArrayLike, rotation: ArrayLike, size: tuple[float, float]) -> Vec:
    """The four corners (4, 3) [m] of a rectangular sole of ``size`` (x, y) centred at a frame."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    return np.asarray(position, dtype=float) + local @ np.asarray(rotation, dtype=float).T
