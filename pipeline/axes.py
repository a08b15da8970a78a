"""Axis and unit conventions: every Motion is in metres, z up. Rotations that bring y-up or x-up data there."""

from __future__ import annotations

import numpy as np

from pipeline.errors import ArtifactError, ConfigError

LENGTH_UNITS: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
"""Metres per unit for the length units mocap files declare."""


def to_z_up(points: np.ndarray, up: str) -> np.ndarray:
    """Rotate (..., 3) points so that the ``up`` axis becomes z (a proper rotation, handedness kept).

    An ``up`` other than "x", "y" or "z" is a ConfigError naming the ingest option ``up_axis``; points whose last
    axis is not 3 long are an ArtifactError (both exit code 2 on the command line, one line each).
    """
    if up not in ("x", "y", "z"):
        raise ConfigError(f"up axis {up!r} is not 'x', 'y' or 'z'; set the ingest option up_axis to the axis that "
                          "points up in the data (x, y or z)", key="up_axis", value=up)
    if np.ndim(points) == 0 or np.shape(points)[-1] != 3:
        raise ArtifactError(f"points of shape {np.shape(points)} cannot be rotated to z up; they must be (..., 3) "
                            "positions, x y z last", shape=np.shape(points))
    if up == "z":
        return points
    if up == "y":  # +90 deg about x: (x, y, z) -> (x, -z, y)
        return np.stack([points[..., 0], -points[..., 2], points[..., 1]], axis=-1)
    # up == "x": -90 deg about y: (x, y, z) -> (-z, y, x)
    return np.stack([-points[..., 2], points[..., 1], points[..., 0]], axis=-1)


def detect_up_axis(points: np.ndarray, valid: np.ndarray) -> str:
    """The axis along which the point cloud is tallest in the median frame (a person is upright).

    ``points`` (T, K, 3), ``valid`` (T, K). Returns "x", "y" or "z" ("z" when nothing is valid).
    """
    extents = []
    for t in range(0, points.shape[0], max(1, points.shape[0] // 200)):
        p = points[t][valid[t]]
        if len(p) >= 3:
            extents.append(p.max(axis=0) - p.min(axis=0))
    if not extents:
        return "z"
    return "xyz"[int(np.argmax(np.median(np.array(extents), axis=0)))]


def yaw_rotation(yaw: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the z axis by ``yaw`` (...) [rad], counter-clockwise seen from above."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((*np.shape(yaw), 3, 3))
    rot[..., 0, 0], rot[..., 0, 1], rot[..., 1, 0], rot[..., 1, 1], rot[..., 2, 2] = c, -s, s, c, 1.0
    return rot
