"""Squat measures: CoM height above the soles, sole motion, and the joint pattern against the demonstration.

The robot's squat and the demonstration differ in duration, depth and number of repetitions, so their joint
trajectories are compared as functions of the squat depth: each trajectory's CoM lowering is normalised to
s in [0, 1] (0 standing, 1 its deepest; the 1st and 99th percentiles of the height, for robustness), frames
are averaged in ``bins`` equal bins of s, and each bin's joint angles are taken relative to the standing
bin. The correlation is Pearson's r between the two (bins × joints) tables of joint displacements: 1 when
the robot bends its joints in the demonstration's proportions at every depth. The upper-body correlation takes the
columns of robot.toml ``[groups]`` ``upper_body`` (the arms of Fig. 5.4).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

def sole_positions(robot: Robot, qs: ArrayLike) -> Vec:
    """(T, 2, 3) [m] world positions of the right and the left sole for configurations (T, nq)."""
    frames = [robot.keypoint_frame(k) for k in ("right_foot", "left_foot")]
    return np.array([[robot.frame_placement(f, q)[0] for f in frames] for q in np.asarray(qs, dtype=float)])


def com_height_above_soles(robot: Robot, qs: ArrayLike, com: ArrayLike | None = None) -> Vec:
    """(T,) [m] CoM height above the mean height of the two soles (CoM from Pinocchio unless given)."""
    qs = np.asarray(qs, dtype=float)
    c = np.array([robot.com(q) for q in qs]) if com is None else np.asarray(com, dtype=float)
    return np.asarray(c[:, 2] - sole_positions(robot, qs)[:, :, 2].mean(axis=1))


def depth_profile(joints: ArrayLike, height: ArrayLike, bins: int = 10) -> Vec:
    """(bins, n) mean joint displacement from standing in each bin of normalised squat depth."""
    j = np.asarray(joints, dtype=float)
    h = np.asarray(height, dtype=float)
    top, bottom = np.percentile(h, 99), np.percentile(h, 1)
    if top - bottom < 1e-4:
        raise InputError(f"the CoM height varies by {1000 * (top - bottom):.2f} mm only: no squat to compare",
                         range_m=float(top - bottom))
    s = np.clip((top - h) / (top - bottom), 0.0, 1.0)
    index = np.minimum((s * bins).astype(int), bins - 1)
    table = np.full((bins, j.shape[1]), np.nan)
    for b in range(bins):
        if np.any(index == b):
            table[b] = j[index == b].mean(axis=0)
    table = _fill(table)
    return np.asarray(table - table[0])


def _fill(table: Vec) -> Vec:
    """Empty bins (a fast passage through some depth) get the joint values interpolated from their neighbours."""
    ok = ~np.isnan(table[:, 0])
    x = np.arange(len(table))
    return np.array([np.interp(x, x[ok], table[ok, i]) for i in range(table.shape[1])]).T


def pattern_correlation(robot_table: ArrayLike, demo_table: ArrayLike, columns: Sequence[int] | None = None) -> float:
    """Pearson's r between two depth profiles (bins, n), over all entries or the given joint columns."""
    a, b = np.asarray(robot_table, dtype=float), np.asarray(demo_table, dtype=float)
    if columns is not None:
        a, b = a[:, list(columns)], b[:, list(columns)]
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def first_feature_correlation(displacement: ArrayLike, feature: ArrayLike) -> float:
    """|Pearson's r| between the robot's joint displacement (n,) at the bottom and the first feature w_1 (n,).

    The first principal component of a squat demonstration is its main synergy; its sign is arbitrary.
    """
    return float(abs(np.corrcoef(np.asarray(displacement, dtype=float), np.asarray(feature, dtype=float))[0, 1]))
