"""Frames for feature extraction: trajectories stacked into one (T, n) array, checked; errors per m."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeline.artifacts import RobotTrajectory
from pipeline.errors import ConfigError, DataError, InputError

Array = NDArray[np.float64]

AUTO = "the data's rank: min(n, T, r), r the numerical rank of the joints the data move"
"""What ``max_components = 0`` means (plugins/features/_rank.py computes r)."""


@dataclass(frozen=True)
class Frames:
    """The frames of one or many trajectories of one robot, stacked: ``X`` (T, n) [rad]."""

    X: Array
    joint_names: tuple[str, ...]
    robot: str
    frames_per_trajectory: tuple[int, ...]
    rates: tuple[float, ...]

    def summary(self) -> dict[str, object]:
        return {"robot": self.robot, "trajectories": len(self.frames_per_trajectory), "frames": int(self.X.shape[0]),
                "frames_per_trajectory": list(self.frames_per_trajectory), "rates_hz": list(self.rates)}


def stack_frames(trajectories: Sequence[RobotTrajectory], method: str) -> Frames:
    """Concatenate the joint angles of ``trajectories``; all must share robot and joint names (in order)."""
    if len(trajectories) == 0:
        raise InputError(f"[features] {method}: no trajectories to fit; add a [retarget] table to the run "
                         "config or set [features] input = \"runs/<run>/02_retarget\" (or a list of such folders)")
    first = trajectories[0]
    for i, traj in enumerate(trajectories):
        if traj.robot != first.robot:
            raise DataError(
                f"[features] {method}: trajectory {i} is for robot {traj.robot!r} but trajectory 0 is for "
                f"{first.robot!r}; a feature basis is fitted to one robot's joints — use trajectories "
                "retargeted to the same robot", index=i, robots=[first.robot, traj.robot])
        if traj.joint_names != first.joint_names:
            raise _joint_mismatch(method, i, first.joint_names, traj.joint_names)
        if traj.n_frames == 0:
            raise DataError(f"[features] {method}: trajectory {i} has no frames; remove it from [features] "
                            "input or rerun the retarget stage that wrote it", index=i)
    X = np.concatenate([t.joint_pos for t in trajectories], axis=0)
    if X.shape[0] < 2:
        raise DataError(f"[features] {method}: only {X.shape[0]} frame in all; a feature basis needs at least "
                        "2 frames of motion — give a longer trajectory", frames=int(X.shape[0]))
    return Frames(X=np.ascontiguousarray(X, dtype=np.float64), joint_names=first.joint_names, robot=first.robot,
                  frames_per_trajectory=tuple(t.n_frames for t in trajectories),
                  rates=tuple(float(t.rate) for t in trajectories))


def _joint_mismatch(method: str, i: int, want: tuple[str, ...], got: tuple[str, ...]) -> DataError:
    missing = [n for n in want if n not in got]
    extra = [n for n in got if n not in want]
    if missing or extra:
        detail = f"lacks {missing} and has extra {extra}"
    else:
        col = next(k for k, (a, b) in enumerate(zip(want, got, strict=True)) if a != b)
        detail = f"has the same joints in another order (column {col} is {got[col]!r}, not {want[col]!r})"
    return DataError(f"[features] {method}: trajectory {i} {detail} compared with trajectory 0; every "
                     "trajectory must have the same joint_names in the same order — retarget them all with the "
                     "same robot model", index=i, missing=missing, extra=extra)


def resolve_components(requested: int, frames: Frames, method: str, limit: int | None = None,
                       limit_reason: str = "", rank: int | None = None) -> int:
    """M from ``max_components``: 0 is ``min(n, T, rank, limit)`` (at least 1); an explicit M must be 1..n and
    fit the frames and ``limit`` (not ``rank``: features past the data's rank are allowed, they carry nothing)."""
    n, T = len(frames.joint_names), int(frames.X.shape[0])
    if requested < 0 or requested > n:
        raise ConfigError(
            f"[features] {method}: max_components = {requested} but the trajectories have n = {n} joints; a "
            f"basis has at most n features — set max_components to 1..{n}, or 0 for {AUTO}",
            key="max_components", value=requested, allowed=[0, n])
    caps = [(T, f"the data have only {T} frames")]
    if limit is not None:
        caps.append((limit, limit_reason))
    cap, reason = min(caps, key=lambda c: c[0])
    if requested == 0:
        return max(1, min(n, cap, n if rank is None else rank))
    if requested > cap:
        raise DataError(f"[features] {method}: max_components = {requested} but {reason}; set max_components "
                        f"to at most {cap} (or 0 to choose it), or fit more varied data",
                        value=requested, allowed=cap)
    return requested


def rms(residual: Array) -> float:
    """RMS over all frames and joints [rad]: ``sqrt(mean((q - q̂)²))``."""
    return float(np.sqrt(np.mean(residual**2)))


def projection_errors(X: Array, offset: Array, W: Array) -> Array:
    """RMS error [rad] of ``X`` reconstructed as ``offset + W[:, :m] y`` with least-squares ``y``, m = 1..M.

    The least-squares reconstruction is the orthogonal projection onto the span of the first m columns,
    computed by Gram–Schmidt (twice, for accuracy) so that the spans are nested; a column inside the span
    of the earlier ones adds nothing. For PCA this is eq. 5.2: ``Σ_{i≤m} (w_iᵀ q) w_i``.
    """
    residual = X - offset
    out = np.zeros(W.shape[1])
    basis: list[Array] = []
    for k in range(W.shape[1]):
        v = W[:, k].astype(np.float64)
        norm0 = float(np.linalg.norm(v))
        for _ in range(2):
            for b in basis:
                v = v - (b @ v) * b
        norm = float(np.linalg.norm(v))
        if norm > 1e-10 * max(norm0, 1e-300):
            b = v / norm
            basis.append(b)
            residual = residual - np.outer(residual @ b, b)
        out[k] = rms(residual)
    return out


def features_below(errors: Array, threshold_rad: float) -> int | None:
    """The smallest m whose error is below ``threshold_rad``, or None."""
    below = np.flatnonzero(errors < threshold_rad)
    return int(below[0]) + 1 if below.size else None
