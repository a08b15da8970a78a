"""Checks of :func:`pipeline.render.render_video`'s inputs: each bad value is an InputError naming it and the fix."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError

if TYPE_CHECKING:
    from pipeline.robot.model import Robot


def as_frames(robot: Robot, frames: ArrayLike | Iterable[ArrayLike]) -> NDArray[np.float64]:
    """(T, nq) finite Pinocchio configurations with non-zero base quaternions, from an array or rows;
    InputError naming the first bad frame otherwise."""
    layout = f"Pinocchio q = [base position (3), base quaternion x y z w (4), {robot.n} joints]"
    if isinstance(frames, np.ndarray):
        rows: list[NDArray[np.float64]] | NDArray[np.float64] = frames.astype(float, copy=False)
        if frames.ndim != 2:
            raise InputError(f"frames has shape {frames.shape}; expected (T, {robot.nq}): one {layout} per row",
                             shape=frames.shape)
    else:
        rows = []
        for i, frame in enumerate(frames):  # type: ignore[arg-type]
            try:
                rows.append(np.asarray(frame, dtype=float))
            except (TypeError, ValueError) as exc:
                raise InputError(f"frame {i} is not numeric ({exc}); expected a {layout}", frame=i) from None
    for i, row in enumerate(rows):
        if row.shape != (robot.nq,):
            raise InputError(f"frame {i} has shape {row.shape}; expected ({robot.nq},): a {layout}",
                             frame=i, shape=row.shape)
    q = np.array(rows, dtype=float).reshape(-1, robot.nq)
    if len(q) == 0:
        raise InputError("no frames to render; expected at least one Pinocchio q")
    bad = np.argwhere(~np.isfinite(q))
    if len(bad):
        raise InputError(f"frames has {len(bad)} non-finite values (first at frame {bad[0][0]}, element "
                         f"{bad[0][1]}); expected finite configurations", frame=int(bad[0][0]))
    norms = np.linalg.norm(q[:, 3:7], axis=1)
    if np.any(norms < 1e-9):
        frame = int(np.argmin(norms))
        raise InputError(f"frame {frame} has a zero base quaternion; expected a unit quaternion (x, y, z, w)",
                         frame=frame)
    return q


def as_points(points: ArrayLike | None, n_frames: int, name: str = "points") -> NDArray[np.float64] | None:
    """(n_frames, K, 3) world points [m] as floats (NaN hides a point; inf is refused), or None for None."""
    if points is None:
        return None
    try:
        pts = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} cannot be converted to floats ({exc}); expected a (T, K, 3) array [m]") from None
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[0] != n_frames:
        raise InputError(f"{name} has shape {pts.shape}; expected ({n_frames}, K, 3): one world position [m] per "
                         "frame and point (NaN hides a point)", shape=pts.shape)
    if np.any(np.isinf(pts)):
        raise InputError(f"{name} has infinite values; use NaN to hide a point")
    return pts


def as_rgba(point_rgba: ArrayLike, n_points: int, name: str = "point_rgba") -> NDArray[np.float32]:
    """(n_points, 4) colours in [0, 1]; one (4,) colour is used for every point."""
    rgba = np.array(point_rgba, dtype=np.float32)
    if rgba.shape == (4,):
        rgba = np.tile(rgba, (n_points, 1))
    if rgba.shape != (n_points, 4) or not np.all(np.isfinite(rgba) & (rgba >= 0) & (rgba <= 1)):
        raise InputError(f"{name} has shape {np.shape(point_rgba)}; expected (4,) or ({n_points}, 4) colours "
                         "in [0, 1]", shape=np.shape(point_rgba))
    return rgba


def check_size(size: Sequence[int], video_format: str) -> tuple[int, int]:
    """(width, height) [px], integers in [16, 4096], both even for ``mp4`` (H.264 yuv420p)."""
    if len(size) != 2 or not all(isinstance(s, int | np.integer) and 16 <= s <= 4096 for s in size):
        raise InputError(f"size is {size!r}; expected (width, height) in pixels, integers from 16 to 4096",
                         size=size)
    width, height = int(size[0]), int(size[1])
    if video_format == "mp4" and (width % 2 or height % 2):
        raise InputError(f"size is {width}x{height}; H.264 (yuv420p) needs an even width and height", size=size)
    return width, height


def stride_for(n_frames: int, fps: float, stride: int | None, max_frames: int | None, max_fps: float | None) -> int:
    """Render every ``step``-th frame: ``stride`` if given, else the smallest step that keeps the video at or
    below ``max_fps``; raised further so that at most ``max_frames`` frames are rendered."""
    if stride is not None and (not isinstance(stride, int | np.integer) or stride < 1):
        raise InputError(f"stride is {stride!r}; expected a positive integer or None", stride=stride)
    if max_frames is not None and (not isinstance(max_frames, int | np.integer) or max_frames < 1):
        raise InputError(f"max_frames is {max_frames!r}; expected a positive integer or None", max_frames=max_frames)
    if max_fps is not None and not (np.isfinite(max_fps) and max_fps > 0):
        raise InputError(f"max_fps is {max_fps!r}; expected a positive number or None", max_fps=max_fps)
    step = int(stride) if stride is not None else max(1, math.ceil(fps / max_fps - 1e-9)) if max_fps else 1
    if max_frames is not None:
        step = max(step, math.ceil(n_frames / max_frames))
    return step



def as_bones(bones: Iterable[tuple[int, int]], n_joints: int) -> NDArray[np.int64]:
    """(B, 2) index pairs into the stick figure's ``n_joints`` joints."""
    pairs = list(bones)
    out = np.array(pairs, dtype=np.int64).reshape(-1, 2) if pairs else np.zeros((0, 2), dtype=np.int64)
    if len(out) and (out.min() < 0 or out.max() >= n_joints):
        raise InputError(f"figure.bones has an index outside 0..{n_joints - 1}; each bone is a pair of joint "
                         "indices into figure.points", bones=out.tolist())
    return out
