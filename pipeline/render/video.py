"""The public video API: :func:`render_video` (Pinocchio configurations), :func:`render_trajectory` (a
:class:`~pipeline.artifacts.RobotTrajectory`) and :func:`render_rollout` (a :class:`~pipeline.artifacts.Rollout`).

Extra world points are drawn as small spheres; a :class:`StickFigure` (e.g. the scaled human keypoints) is
drawn as spheres and capsules beside the robot; each frame carries its time stamp; a free camera follows the
pelvis at a fixed distance, azimuth and elevation.
"""

from __future__ import annotations

import copy
import math
import numbers
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.errors import InputError
from pipeline.render.backend import Backend, pick_backend
from pipeline.render.inputs import as_bones, as_frames, as_points, as_rgba, check_size, stride_for
from pipeline.render.writers import VideoFormat, resolve_format

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

Quality = Literal["fast", "full"]
DEFAULT_POINT_RGBA = (1.0, 0.1, 0.75, 1.0)  # magenta: absent from the scene (grey robot, blue floor and sky)
DEFAULT_FIGURE_RGBA = (0.1, 0.85, 0.2, 1.0)  # green: the human stick figure (absent from the scene)
BESIDE = 0.6
"""A :class:`StickFigure` with no offset is drawn this many ``model.stat.extent`` to the camera's right."""
HUMAN_BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "left_hip"), ("pelvis", "right_hip"), ("left_hip", "left_knee"), ("right_hip", "right_knee"),
    ("left_knee", "left_ankle"), ("right_knee", "right_ankle"), ("pelvis", "chest"), ("chest", "head"),
    ("chest", "left_shoulder"), ("chest", "right_shoulder"), ("left_shoulder", "left_elbow"),
    ("right_shoulder", "right_elbow"), ("left_elbow", "left_hand"), ("right_elbow", "right_hand"))
"""The stick figure over the pipeline's keypoint names (robot.toml [frames])."""


def bones_between(names: Sequence[str], pairs: Iterable[tuple[str, str]] = HUMAN_BONES) -> list[tuple[int, int]]:
    """Index pairs into ``names`` of the ``pairs`` whose both ends are present (a keypoint missing drops its bones)."""
    index = {name: i for i, name in enumerate(names)}
    return [(index[a], index[b]) for a, b in pairs if a in index and b in index]


@dataclass(frozen=True)
class TrackingCamera:
    """A free camera that looks at the pelvis (plus ``offset``) from a fixed distance, azimuth and elevation.

    ``None`` takes the scene's values: distance ``1.8 * stat.extent``, azimuth and elevation from
    ``<visual><global>``. With ``follow_height`` False the look-at height is the clip's mean pelvis height,
    so the image does not bob when the robot squats.
    """

    distance: float | None = None
    azimuth: float | None = None
    elevation: float | None = None
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    follow_height: bool = False


@dataclass(frozen=True)
class StickFigure:
    """A figure drawn beside the robot: ``points`` (T, J, 3) [m, world] as spheres, ``bones`` (i, j) as capsules.

    ``offset`` [m] shifts it in the world; None puts it :data:`BESIDE` to the camera's right (the camera then
    looks between the robot and the figure and steps back by the shift). NaN hides a joint in a frame.
    """

    points: ArrayLike
    bones: Sequence[tuple[int, int]] = ()
    offset: tuple[float, float, float] | None = None
    rgba: tuple[float, float, float, float] = DEFAULT_FIGURE_RGBA
    radius: float = 0.008


@dataclass(frozen=True)
class RenderResult:
    """What :func:`render_video` wrote."""

    path: Path
    video_format: Literal["mp4", "gif"]
    frames: int
    fps: float
    size: tuple[int, int]
    stride: int
    backend: Backend
    isolated: bool
    seconds: float = field(compare=False)

    @property
    def render_fps(self) -> float:
        """Frames rendered and encoded per second of wall time (including a child's start-up)."""
        return self.frames / self.seconds if self.seconds > 0 else math.inf


def _camera_right(azimuth: float) -> NDArray[np.float64]:
    """The horizontal unit vector to the right in the image of a MuJoCo free camera at ``azimuth`` [deg]."""
    a = math.radians(azimuth)
    return np.array([math.sin(a), -math.cos(a), 0.0])


def _figure(figure: StickFigure | None, n_frames: int, keep: NDArray[np.int64], default_offset: NDArray[np.float64],
            ) -> tuple[NDArray[np.float64] | None, NDArray[np.int64], NDArray[np.float32], NDArray[np.float64]]:
    """The figure's shifted joints for the kept frames, its bones, colour and the shift applied [m]."""
    if figure is None:
        return None, np.zeros((0, 2), dtype=np.int64), np.ones(4, dtype=np.float32), np.zeros(3)
    pts = as_points(figure.points, n_frames, "figure.points")
    assert pts is not None
    offset = default_offset if figure.offset is None else np.asarray(figure.offset, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise InputError(f"figure.offset is {figure.offset!r}; expected a finite (x, y, z) shift [m] or None")
    if not (np.isfinite(figure.radius) and figure.radius > 0):
        raise InputError(f"figure.radius is {figure.radius!r}; expected a positive radius [m]")
    rgba = as_rgba(figure.rgba, 1, "figure.rgba")[0]
    return pts[keep] + offset, as_bones(figure.bones, pts.shape[1]), rgba, offset


def render_video(
    robot: Robot,
    frames: ArrayLike | Iterable[ArrayLike],
    path: str | os.PathLike[str],
    *,
    fps: float,
    size: tuple[int, int] = (320, 240),
    points: ArrayLike | None = None,
    point_radius: float = 0.015,
    point_rgba: ArrayLike = DEFAULT_POINT_RGBA,
    figure: StickFigure | None = None,
    camera: TrackingCamera | None = None,
    stride: int | None = None,
    max_frames: int | None = 900,
    max_fps: float | None = 30.0,
    time_overlay: bool = True,
    start_time: float = 0.0,
    video_format: VideoFormat = "auto",
    quality: Quality = "fast",
    isolate: bool | None = None,
) -> RenderResult:
    """Render Pinocchio configurations ``frames`` (T, nq) of ``robot`` to a video file of ``size`` (width, height).

    ``fps`` is the sample rate of ``frames`` [Hz]; the video plays in real time at ``fps / stride``. With
    ``stride`` None it is the smallest step that keeps the video at most ``max_fps``; either way it is raised
    so that at most ``max_frames`` frames are rendered. ``points`` (T, K, 3) [m, world] are drawn as spheres of
    ``point_radius`` and ``point_rgba`` ((4,) or (K, 4)); NaN hides a point in a frame. ``figure`` is drawn
    beside the robot (:class:`StickFigure`). With ``time_overlay`` each frame shows ``t = start_time + i / fps``
    of the sample it shows, in its top-left corner.

    ``video_format``: "mp4" (H.264, needs imageio-ffmpeg), "gif" (Pillow) or "auto" (GIF for a ``.gif``
    path, else MP4, falling back to GIF with a warning when ffmpeg is missing). A GIF is written to
    ``path`` with the suffix ``.gif``; the returned :class:`RenderResult` has the real path. An MP4 is
    an MP4 container whatever the suffix. The file appears atomically (temporary file, then os.replace).

    ``quality`` "fast" uses a 1024² shadow map and no multisampling (about twice as fast on a CPU, slightly
    jagged edges); "full" keeps the scene's settings. ``isolate``: see the package docstring.

    Raises InputError for bad arguments, RenderingUnavailableError when no GL context can be made.
    """
    start = time.perf_counter()
    q = as_frames(robot, frames)
    pts = as_points(points, len(q))
    if isinstance(fps, bool) or not (isinstance(fps, numbers.Real) and np.isfinite(fps) and fps > 0):
        raise InputError(f"fps is {fps!r}; expected the positive sample rate of frames [Hz]", fps=fps)
    if quality not in ("fast", "full"):
        raise InputError(f"quality is {quality!r}; expected 'fast' or 'full'", quality=quality)
    if not (np.isfinite(point_radius) and point_radius > 0):
        raise InputError(f"point_radius is {point_radius!r}; expected a positive radius [m]")
    if not np.isfinite(start_time):
        raise InputError(f"start_time is {start_time!r}; expected the finite time of the first frame [s]")
    out_format, out_path = resolve_format(Path(path), video_format)
    width, height = check_size(size, out_format)
    rgba = as_rgba(point_rgba, 0 if pts is None else pts.shape[1])
    step = stride_for(len(q), float(fps), stride, max_frames, max_fps)
    camera = camera or TrackingCamera()

    keep = np.arange(0, len(q), step)
    qpos = np.array([robot.mj_qpos(qi) for qi in q[keep]])
    model = copy.copy(robot.mj_model)  # private: the robot's model is shared and must not change
    if qpos.shape[1] != model.nq:
        raise InputError(f"{robot.name}: the MuJoCo model has nq = {model.nq} but q gives {qpos.shape[1]}")
    vis = model.vis
    vis.global_.offwidth = max(int(vis.global_.offwidth), width)
    vis.global_.offheight = max(int(vis.global_.offheight), height)
    if quality == "fast":
        vis.quality.shadowsize = min(int(vis.quality.shadowsize), 1024)
        vis.quality.offsamples = 0

    offset = np.asarray(camera.offset, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise InputError(f"camera.offset is {camera.offset!r}; expected a finite (x, y, z) offset [m]")
    if camera.distance is not None and not (np.isfinite(camera.distance) and camera.distance > 0):
        raise InputError(f"camera.distance is {camera.distance!r}; expected a positive distance [m] or None")
    azimuth = float(camera.azimuth if camera.azimuth is not None else vis.global_.azimuth)
    extent = float(model.stat.extent)
    fig_pts, bones, fig_rgba, shift = _figure(figure, len(q), keep, BESIDE * extent * _camera_right(azimuth))
    lookat = qpos[:, :3] + offset + shift / 2
    if not camera.follow_height:
        lookat[:, 2] = qpos[:, 2].mean() + offset[2] + shift[2] / 2
    distance = camera.distance if camera.distance is not None else 1.8 * extent + float(np.linalg.norm(shift))
    backend, isolated = pick_backend(isolate)  # chooses MUJOCO_GL before the job module imports mujoco
    from pipeline.render.job import Job, run_job, run_job_in_child

    job = Job(model=model, qpos=qpos, lookat=lookat, times=start_time + keep / float(fps),
              points=None if pts is None else pts[keep], rgba=rgba, radius=float(point_radius),
              figure=fig_pts, bones=bones, figure_rgba=fig_rgba,
              figure_radius=float(figure.radius) if figure is not None else 0.0,
              distance=float(distance), azimuth=azimuth,
              elevation=float(camera.elevation if camera.elevation is not None else vis.global_.elevation),
              width=width, height=height, fps=float(fps) / step, video_format=out_format,
              time_overlay=bool(time_overlay), path=out_path.resolve())
    if isolated:
        run_job_in_child(job, backend)
    else:
        run_job(job, backend)
    return RenderResult(path=out_path, video_format=out_format, frames=len(qpos), fps=job.fps, size=(width, height),
                        stride=step, backend=backend, isolated=isolated, seconds=time.perf_counter() - start)


def render_trajectory(robot: Robot, traj: RobotTrajectory, path: str | os.PathLike[str],
                      points: ArrayLike | None = None, **kw: Any) -> RenderResult:
    """Render a retargeted :class:`RobotTrajectory` (``fps`` defaults to ``traj.rate``); see :func:`render_video`."""
    if not isinstance(traj, RobotTrajectory):
        raise InputError(f"expected a RobotTrajectory, got {type(traj).__name__}")
    if traj.robot != robot.name:
        raise InputError(f"the trajectory is for robot {traj.robot!r} but the robot is {robot.name!r}",
                         robot=traj.robot)
    joints = _joints_in_model_order(robot, traj.joint_names, traj.joint_pos, "robot_trajectory")
    q = np.array([robot.q(p, quat, j) for p, quat, j in zip(traj.base_pos, traj.base_quat, joints, strict=True)])
    kw.setdefault("fps", traj.rate)
    return render_video(robot, q.reshape(-1, robot.nq), path, points=points, **kw)


def render_rollout(robot: Robot, rollout: Rollout, path: str | os.PathLike[str], **kw: Any) -> RenderResult:
    """Render what a :class:`Rollout` measured (``fps`` from its sample times, the time stamps from
    ``rollout.time``); see :func:`render_video`."""
    if not isinstance(rollout, Rollout):
        raise InputError(f"expected a Rollout, got {type(rollout).__name__}")
    if rollout.robot != robot.name:
        raise InputError(f"the rollout is for robot {rollout.robot!r} but the robot is {robot.name!r}",
                         robot=rollout.robot)
    joints = _joints_in_model_order(robot, rollout.joint_names, rollout.joint_pos, "rollout")
    q = np.array([robot.q(p, quat, j) for p, quat, j in zip(rollout.base_pos, rollout.base_quat, joints, strict=True)])
    if "fps" not in kw:
        dt = np.diff(rollout.time)
        if len(dt) == 0:
            raise InputError("the rollout has a single sample: pass fps= to render it")
        if not np.all(dt > 0):
            raise InputError("rollout.time is not strictly increasing; pass fps= or fix the times")
        kw["fps"] = 1.0 / float(np.median(dt))
    kw.setdefault("start_time", float(rollout.time[0]))
    return render_video(robot, q.reshape(-1, robot.nq), path, **kw)


def _joints_in_model_order(robot: Robot, names: tuple[str, ...], joint_pos: NDArray[np.float64],
                           kind: str) -> NDArray[np.float64]:
    if tuple(names) == robot.joint_names:
        return joint_pos
    if sorted(names) != sorted(robot.joint_names):
        missing = sorted(set(robot.joint_names) - set(names))
        extra = sorted(set(names) - set(robot.joint_names))
        raise InputError(f"{kind}.joint_names do not match {robot.name}'s joints (missing {missing}, unknown {extra})",
                         missing=missing, unknown=extra)
    index = [names.index(n) for n in robot.joint_names]
    return joint_pos[:, index]
