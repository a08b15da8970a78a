"""A render job: everything one video needs, the same in this process and in a child (saved as MJB + npz + JSON).

:func:`run_job` steps through the frames: set qpos, forward kinematics, move the camera, add the extra
points and the stick figure's bones as user geoms, render, draw the time stamp, append to the writer.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from pipeline.render.backend import CHILD_TIMEOUT_S, Backend, RenderError, child_env, tail
from pipeline.render.overlay import draw_time
from pipeline.render.renderer import OffscreenRenderer
from pipeline.render.writers import atomic_writer

_SCALARS = ("radius", "figure_radius", "distance", "azimuth", "elevation", "width", "height", "fps", "video_format",
            "time_overlay")


@dataclass
class Job:
    """Everything one video needs, per rendered frame, in this process or (saved and loaded) in a child."""

    model: Any  # a private mujoco.MjModel copy (offscreen buffer and quality already set)
    qpos: NDArray[np.float64]  # (F, nq) MuJoCo qpos
    lookat: NDArray[np.float64]  # (F, 3)
    times: NDArray[np.float64]  # (F,) [s] stamped into each frame when time_overlay
    points: NDArray[np.float64] | None  # (F, K, 3), NaN rows are not drawn
    rgba: NDArray[np.float32]  # (K, 4)
    radius: float
    figure: NDArray[np.float64] | None  # (F, J, 3) the stick figure's joints, already shifted beside the robot
    bones: NDArray[np.int64]  # (B, 2) index pairs into figure's joints
    figure_rgba: NDArray[np.float32]  # (4,)
    figure_radius: float
    distance: float
    azimuth: float
    elevation: float
    width: int
    height: int
    fps: float
    video_format: Literal["mp4", "gif"]
    time_overlay: bool
    path: Path

    @property
    def extra_geoms(self) -> int:
        """User geoms a frame may add: one per point, one per figure joint and one per bone."""
        points = 0 if self.points is None else self.points.shape[1]
        figure = 0 if self.figure is None else self.figure.shape[1] + len(self.bones)
        return points + figure

    def save(self, folder: Path) -> None:
        """Write the job into ``folder``: the compiled model (MJB), the arrays (npz) and the scalars (JSON)."""
        mujoco.mj_saveModel(self.model, str(folder / "model.mjb"), None)
        arrays: dict[str, Any] = {"qpos": self.qpos, "lookat": self.lookat, "times": self.times, "rgba": self.rgba,
                                  "bones": self.bones, "figure_rgba": self.figure_rgba}
        if self.points is not None:
            arrays["points"] = self.points
        if self.figure is not None:
            arrays["figure"] = self.figure
        np.savez(folder / "arrays.npz", **arrays)
        meta = {k: getattr(self, k) for k in _SCALARS}
        (folder / "job.json").write_text(json.dumps({**meta, "path": str(self.path)}))

    @classmethod
    def load(cls, folder: Path) -> Job:
        """The job that :meth:`save` wrote into ``folder`` (arrays read without pickle)."""
        meta = json.loads((folder / "job.json").read_text())
        with np.load(folder / "arrays.npz", allow_pickle=False) as arrays:
            points = arrays["points"] if "points" in arrays.files else None
            figure = arrays["figure"] if "figure" in arrays.files else None
            named: dict[str, Any] = {k: arrays[k] for k in ("qpos", "lookat", "times", "rgba", "bones", "figure_rgba")}
        model = mujoco.MjModel.from_binary_path(str(folder / "model.mjb"))
        return cls(model=model, points=points, figure=figure, **named, **{**meta, "path": Path(meta["path"])})


def _add_extras(renderer: OffscreenRenderer, job: Job, i: int) -> None:
    if job.points is not None:
        for k, point in enumerate(job.points[i]):
            if np.all(np.isfinite(point)):
                renderer.add_sphere(point, job.radius, job.rgba[k])
    if job.figure is not None:
        joints = job.figure[i]
        seen = np.all(np.isfinite(joints), axis=1)
        for point in joints[seen]:
            renderer.add_sphere(point, 1.4 * job.figure_radius, job.figure_rgba)
        for a, b in job.bones:
            if seen[a] and seen[b]:
                renderer.add_capsule(joints[a], joints[b], job.figure_radius, job.figure_rgba)


def run_job(job: Job, backend: Backend) -> None:
    """Render every frame of ``job`` in this process and write the video atomically."""
    model = job.model
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = job.distance, job.azimuth, job.elevation
    with (OffscreenRenderer(model, job.width, job.height, backend, max_geom=10_000 + job.extra_geoms) as renderer,
          atomic_writer(job.path, job.video_format, job.fps) as writer):
        for i, qpos in enumerate(job.qpos):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            camera.lookat[:] = job.lookat[i]
            renderer.update_scene(data, camera)
            _add_extras(renderer, job, i)
            frame = renderer.render()
            writer.append(draw_time(frame, float(job.times[i])) if job.time_overlay else frame)


def run_job_in_child(job: Job, backend: Backend) -> None:
    """Save ``job``, render it with ``python -m pipeline.render --job`` under a clean ``MUJOCO_GL``."""
    with tempfile.TemporaryDirectory(prefix="synergy-render-") as folder:
        job.save(Path(folder))
        try:
            proc = subprocess.run([sys.executable, "-m", "pipeline.render", "--job", folder, backend],
                                  env=child_env(backend), capture_output=True, text=True, check=False,
                                  timeout=CHILD_TIMEOUT_S + len(job.qpos))
        except subprocess.TimeoutExpired as exc:
            raise RenderError(f"the render child process timed out after {exc.timeout:.0f} s") from None
    if proc.returncode != 0:
        raise RenderError(f"the render child process ({backend}) failed with exit code {proc.returncode}: "
                          f"{tail(proc.stderr)}", stderr=proc.stderr)
