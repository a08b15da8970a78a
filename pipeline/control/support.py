"""Support polygon: convex hull of the soles in contact, and the ZMP's signed distance inside it."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec = NDArray[np.float64]


def convex_hull(points: ArrayLike) -> Vec:
    """Counter-clockwise convex hull (H, 2) of 2-D points (Andrew's monotone chain), starting at the
    lexicographically smallest point; collinear and repeated points are dropped.

    The scan runs on Python floats (the same IEEE double arithmetic as numpy's, a few times faster for the
    handful of sole corners it gets per call).
    """
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def signed_distance(point: ArrayLike, hull: ArrayLike) -> float:
    """Distance [m] from ``point`` to the boundary of the CCW convex polygon ``hull``; > 0 inside.

    NaN when the point is NaN or the hull is empty. (Python floats over the few edges: numpy's per-call overhead
    was most of the cost.)
    """
    px, py = (float(v) for v in np.asarray(point, dtype=float).reshape(2))
    h = np.asarray(hull, dtype=float).reshape(-1, 2).tolist()
    if len(h) == 0 or not (math.isfinite(px) and math.isfinite(py)):
        return float("nan")
    if len(h) == 1:
        dx, dy = px - h[0][0], py - h[0][1]
        return -math.sqrt(dx * dx + dy * dy)
    dist = math.inf
    inside = True
    for (ax, ay), (bx, by) in zip(h, h[1:] + h[:1], strict=True):
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        t = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
        dx, dy = px - (ax + t * ex), py - (ay + t * ey)
        dist = min(dist, math.sqrt(dx * dx + dy * dy))
        inside = inside and ex * ry - ey * rx >= 0
    if len(h) < 3:
        return -dist
    return dist if inside else -dist


def sole_corners(position: ArrayLike, rotation: ArrayLike, size: tuple[float, float]) -> Vec:
    """The four corners (4, 3) [m] of a rectangular sole of ``size`` (x, y) centred at a frame."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    return np.asarray(position, dtype=float) + local @ np.asarray(rotation, dtype=float).T
