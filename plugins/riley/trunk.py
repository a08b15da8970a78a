"""The best the robot's trunk can do for the human's: the keypoints a degree of freedom the robot lacks above its
limbs leaves out of reach.

The *trunk keypoints* are those with no segment of their own in their chain (:func:`plugins.riley.reach.chains`:
the pelvis, the hips, the chest, the head and the shoulders, the roots of the limbs); the robot moves them relative
to its pelvis only with its *trunk joints*, the union of their chains' joints (HOAP-2: the waist pitch; the kid
robot: waist yaw and pitch). :func:`trunk_fit` places the robot's trunk onto the human's in every frame asked for:
for each sample of the trunk joints on a grid within their limits, the rigid placement of the robot's pelvis that
fits the robot's trunk keypoints to their targets best (least squares, Kabsch), and of those the best (a coarse grid
of :data:`COARSE` samples per joint, then a search on the fine grid, :data:`SUB` times as fine, around its best).
The legs, the velocity bound and the other keypoints are left out: they only add constraints, so no pose of the
robot brings the trunk keypoints nearer their targets all together than this fit (to the grid's ``resolution``).
Its residual at a keypoint is the offset the robot's trunk must leave there; where it exceeds the RMS target by
more than the resolution, the human's trunk takes a pose (a twist or a sideways lean of the shoulders against the
hips) that the robot's trunk joints cannot, wherever the pelvis goes: :func:`plugins.riley.reach.reach_report`
classes the keypoint's frame ``beyond_trunk`` (out of reach) and leaves it out of the reachable RMS. The fit is
unweighted, as the RMS is: on HOAP-2 a trunk twisted 30° against the hips is fitted by turning the pelvis most of
the way, the hips (the shorter lever) 1.8 cm off and the shoulders 0.7 cm. The human's *twist* (the shoulder
line's turn against the hip line about the pelvis-chest axis) is measured beside it, with the range of it the
robot's trunk joints can make (HOAP-2's: none).

A trunk with more than :data:`MAX_JOINTS` joints (G1's hip and shoulder keypoints sit behind a hip or shoulder
joint: 7) is not fitted (:func:`trunk_model` returns None): such a trunk moves its keypoints in most ways the
human's does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pipeline.robot.model import Robot
    from plugins.riley.reach import Chain

COARSE = {0: 1, 1: 17, 2: 7}
"""Samples per trunk joint of the coarse grid, by the number of trunk joints."""
SUB = 8
"""Fine-grid steps per coarse step: from the best coarse sample the search halves its step (4, 2, 1 fine steps),
each time keeping the best of the samples one step either side per joint."""
MAX_JOINTS = max(COARSE)
"""The most trunk joints fitted (a grid over more is too large to search per frame)."""
TWIST_KEYS = ("left_hip", "right_hip", "left_shoulder", "right_shoulder", "pelvis", "chest")
"""The keypoints the twist is measured from."""


@dataclass(frozen=True)
class TrunkModel:
    """The robot's trunk keypoints' positions in its pelvis (base) frame at every sample of the fine grid."""

    keypoints: tuple[str, ...]
    joints: tuple[int, ...]
    """The trunk joints (indices into the joint vector)."""
    shape: tuple[int, ...]
    """The fine grid's samples per joint."""
    points: np.ndarray
    """(S, G, 3) [m] the trunk keypoints at each fine-grid sample (C order over ``shape``)."""
    resolution: float
    """[m] half the largest move of the trunk keypoints together (the root of the sum of their squared moves) between
    neighbouring fine-grid samples, summed over the joints: the residual (that root sum) of the grid's best fit is
    within this of the best over the joints' whole range (a rigid fit's residual moves no more than its points do),
    and so, to first order, is each keypoint's."""
    twist_range_deg: tuple[float, float] | None
    """The smallest and largest twist the robot's trunk joints make (None without the :data:`TWIST_KEYS`)."""


def trunk_model(robot: Robot, keypoints: Sequence[str], chains: dict[str, Chain]) -> TrunkModel | None:
    """The trunk of ``robot`` for the ``keypoints`` it has ``chains`` for; None with fewer than two trunk keypoints or
    more than :data:`MAX_JOINTS` trunk joints."""
    group = tuple(k for k in keypoints if k in chains and not chains[k].segments)
    joints = tuple(sorted({j for k in group for j in chains[k].joints}))
    if len(group) < 2 or len(joints) > MAX_JOINTS:
        return None
    fine = SUB * (COARSE[len(joints)] - 1) + 1
    shape = (fine,) * len(joints)
    axes = [np.linspace(max(float(robot.lower[j]), -np.pi), min(float(robot.upper[j]), np.pi), fine) for j in joints]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(joints)) if joints else np.zeros((1, 0))
    q = np.array(robot.pose_q("stand"), dtype=float)
    q[:7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]  # the base at the origin: positions in the pelvis frame
    frames = [robot.keypoint_frame(k) for k in group]
    points = np.empty((len(grid), len(group), 3))
    for s, values in enumerate(grid):
        q[[7 + j for j in joints]] = values
        points[s] = [robot.frame_placement(f, q)[0] for f in frames]
    cube = points.reshape(*shape, len(group), 3)
    resolution = 0.0
    for axis in range(len(joints)):
        step = np.sqrt(np.sum(np.diff(cube, axis=axis) ** 2, axis=(-1, -2)))  # the group's move per fine step
        resolution += float(step.max()) / 2
    twist = None
    if all(k in group for k in TWIST_KEYS):
        angles = np.degrees(twist_angle(points, group))
        twist = (float(angles.min()), float(angles.max()))
    return TrunkModel(keypoints=group, joints=joints, shape=shape, points=points, resolution=resolution,
                      twist_range_deg=twist)


def twist_angle(points: np.ndarray, keypoints: Sequence[str]) -> np.ndarray:
    """(...) [rad] the twist of ``points`` (..., P, 3) of ``keypoints`` (which hold :data:`TWIST_KEYS`): the signed
    angle from the hip line (left minus right hip) to the shoulder line about the pelvis-chest axis, both projected
    on the plane normal to it (positive: the left shoulder turned forward of the left hip, about the up axis)."""
    at = {k: points[..., keypoints.index(k), :] for k in TWIST_KEYS}
    axis = at["chest"] - at["pelvis"]
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    hips, shoulders = at["left_hip"] - at["right_hip"], at["left_shoulder"] - at["right_shoulder"]
    hips = hips - np.sum(hips * axis, axis=-1, keepdims=True) * axis
    shoulders = shoulders - np.sum(shoulders * axis, axis=-1, keepdims=True) * axis
    return np.asarray(np.arctan2(np.sum(np.cross(hips, shoulders) * axis, axis=-1), np.sum(hips * shoulders, axis=-1)))


def _centred(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``source`` ((S, G, 3), the same for every frame, or (F, S, G, 3)) and ``target`` (F, G, 3) about their
    centroids, and the cross-covariances (F, S, 3, 3)."""
    src = source - source.mean(axis=-2, keepdims=True)
    dst = target - target.mean(axis=1, keepdims=True)
    h = np.matmul(np.swapaxes(src, -1, -2)[None] if src.ndim == 3 else np.swapaxes(src, -1, -2), dst[:, None])
    return src, dst, h


def _fit_errors(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(F, S) [m²] the sum of squared distances left by the best rigid motion of ``source`` onto ``target``
    (:func:`_centred`'s shapes): ``|src|² + |dst|² − 2 (σ1 + σ2 ± σ3)``, the sign of ``det H`` on the smallest
    singular value σ3 of the cross-covariance H (a rotation, never a reflection)."""
    src, dst, h = _centred(source, target)
    sv = np.sqrt(np.maximum(np.linalg.eigvalsh(np.matmul(np.swapaxes(h, -1, -2), h)), 0.0))  # ascending
    sign = np.where(np.linalg.det(h) < 0, -1.0, 1.0)
    inner = sv[..., 2] + sv[..., 1] + sign * sv[..., 0]
    return np.asarray(np.sum(src**2, axis=(-1, -2)) + np.sum(dst**2, axis=(-1, -2))[:, None] - 2 * inner)


def _residuals(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(F, G) [m] each keypoint's distance after the best rigid motion of ``source`` (F, G, 3) onto ``target``
    (F, G, 3) (Kabsch)."""
    src, dst, h = _centred(source[:, None], target)
    u, _, vt = np.linalg.svd(h[:, 0])
    d = np.where(np.linalg.det(np.matmul(u, vt)) < 0, -1.0, 1.0)
    vt[:, -1, :] *= d[:, None]
    fitted = np.matmul(src[:, 0], np.matmul(u, vt))  # row vectors: dst ≈ src · U D Vᵀ
    return np.asarray(np.linalg.norm(fitted - dst, axis=-1))


def trunk_fit(model: TrunkModel, targets: np.ndarray, frames: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(T, G) [m] the residual of every trunk keypoint in the trunk's best fit to ``targets`` (T, G, 3) (the trunk
    keypoints' targets, in ``model.keypoints`` order), in the frames where ``frames`` (T,) is set; NaN elsewhere."""
    out = np.full(targets.shape[:2], np.nan)
    rows = np.flatnonzero(frames)
    m = len(model.joints)
    coarse = np.arange(0, model.shape[0], SUB) if m else np.zeros(1, int)
    coarse_idx = np.ravel_multi_index(np.meshgrid(*([coarse] * m), indexing="ij"), model.shape).ravel() if m \
        else np.zeros(1, int)
    offsets = np.stack(np.meshgrid(*([np.arange(-1, 2)] * m), indexing="ij"), axis=-1).reshape(-1, m)
    for start in range(0, len(rows), chunk):
        idx = rows[start:start + chunk]
        x = targets[idx]
        best = coarse_idx[np.argmin(_fit_errors(model.points[coarse_idx], x), axis=1)]  # (F,)
        step = SUB // 2
        while m and step >= 1:
            centre = np.stack(np.unravel_index(best, model.shape), axis=-1)  # (F, m)
            near = np.clip(centre[:, None, :] + step * offsets[None], 0, model.shape[0] - 1)  # (F, K, m)
            near_idx = np.ravel_multi_index(tuple(np.moveaxis(near, -1, 0)), model.shape)  # (F, K)
            best = near_idx[np.arange(len(idx)), np.argmin(_fit_errors(model.points[near_idx], x), axis=1)]
            step //= 2
        out[idx] = _residuals(model.points[best], x)
    return out
