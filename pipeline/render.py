"""Offscreen video of robot motion: MuJoCo renders, imageio-ffmpeg writes H.264 MP4 (Pillow GIF as fallback).

Use :func:`rendering_available` first, then :func:`render_video` (Pinocchio configurations),
:func:`render_trajectory` (a :class:`~pipeline.artifacts.RobotTrajectory`) or :func:`render_rollout`
(a :class:`~pipeline.artifacts.Rollout`). Extra world points (e.g. scaled marker targets) are drawn as
small spheres; a free camera follows the pelvis at a fixed distance, azimuth and elevation.

How the OpenGL backend is chosen (``MUJOCO_GL``)
------------------------------------------------
MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and ``mujoco.Renderer`` is bound to
that choice (GLFW when unset, which needs a display). This module works whatever the import order:

1. At import, if mujoco is not imported yet, it does ``os.environ.setdefault("MUJOCO_GL", ...)`` with
   ``egl`` (or ``osmesa`` when only libOSMesa is found). A value you set yourself wins. Importing
   ``pipeline.render`` before anything imports mujoco therefore also makes ``mujoco.Renderer`` headless
   for the rest of the process.
2. It never relies on that choice itself: it makes its GL context from the backend module directly
   (``mujoco.egl.GLContext``, then ``mujoco.osmesa.GLContext``; the one named in ``MUJOCO_GL`` first), so
   it renders in-process even when mujoco was imported earlier with another or no ``MUJOCO_GL``.
3. When no context can be made in this process (PyOpenGL already bound to another platform, e.g.
   ``PYOPENGL_PLATFORM=glx``, or a GL library that refuses), it renders in a child Python process started
   with a clean ``MUJOCO_GL``/``PYOPENGL_PLATFORM``: the parent sends the compiled model (MJB) and the
   frames, the child writes the video. ``isolate=True`` forces that path; ``isolate=False`` forbids it.

On a machine without a GPU, Mesa's EGL (llvmpipe) renders on the CPU; OSMesa needs Debian's ``libosmesa6``.
"""

from __future__ import annotations

import copy
import ctypes.util
import functools
import json
import math
import numbers
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

if "mujoco" not in sys.modules:  # must precede `import mujoco` to matter; a user's MUJOCO_GL wins
    _GL_DEFAULT = "egl" if ctypes.util.find_library("EGL") else "osmesa" if ctypes.util.find_library("OSMesa") else ""
    if _GL_DEFAULT:
        os.environ.setdefault("MUJOCO_GL", _GL_DEFAULT)

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.errors import InputError, SynergyError

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

__all__ = [
    "DEFAULT_POINT_RGBA",
    "RenderError",
    "RenderResult",
    "RenderingUnavailableError",
    "TrackingCamera",
    "render_rollout",
    "render_trajectory",
    "render_video",
    "rendering_available",
    "rendering_backend",
]

Backend = Literal["egl", "osmesa"]
VideoFormat = Literal["auto", "mp4", "gif"]
Quality = Literal["fast", "full"]

BACKENDS: tuple[Backend, ...] = ("egl", "osmesa")
DEFAULT_POINT_RGBA = (1.0, 0.1, 0.75, 1.0)  # magenta: absent from the scene (grey robot, blue floor and sky)
ENABLE_HINT = ("enable it with MUJOCO_GL=egl (Mesa EGL: apt-get install libegl1 libgl1-mesa-dri) or "
               "MUJOCO_GL=osmesa (apt-get install libosmesa6); check with pipeline.render.rendering_available()")
_IMPORT_ROOT = Path(__file__).resolve().parents[1]  # holds the pipeline package: a checkout or site-packages
_CHILD_TIMEOUT_S = 60.0  # probe; a render adds 1 s per frame


class RenderError(SynergyError, RuntimeError):
    """Rendering or encoding a video failed."""


class RenderingUnavailableError(RenderError):
    """No offscreen OpenGL context can be created on this machine (see :data:`ENABLE_HINT`)."""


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


# -- availability -------------------------------------------------------------------------------------
def _backend_order() -> list[Backend]:
    preferred = os.environ.get("MUJOCO_GL", "").strip().lower()
    return sorted(BACKENDS, key=lambda b: b != preferred)


@dataclass(frozen=True)
class _Probe:
    backend: Backend | None
    reasons: tuple[str, ...]


@functools.cache
def _inprocess_probe() -> _Probe:
    reasons: list[str] = []
    for backend in _backend_order():
        error = _try_render(backend)
        if error is None:
            return _Probe(backend, tuple(reasons))
        reasons.append(f"{backend} in this process: {error}")
    return _Probe(None, tuple(reasons))


@functools.cache
def _child_probe() -> _Probe:
    reasons: list[str] = []
    for backend in _backend_order():
        try:
            proc = subprocess.run([sys.executable, "-m", "pipeline.render", "--probe", backend],
                                  env=_child_env(backend), capture_output=True, text=True,
                                  timeout=_CHILD_TIMEOUT_S, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            reasons.append(f"{backend} in a child process: {type(exc).__name__}: {exc}")
            continue
        if proc.returncode == 0:
            return _Probe(backend, tuple(reasons))
        reasons.append(f"{backend} in a child process: {_tail(proc.stderr) or f'exit code {proc.returncode}'}")
    return _Probe(None, tuple(reasons))


def rendering_available() -> bool:
    """Whether an offscreen GL context can be created here (EGL, then OSMesa; in this process or a child).

    Cached; never raises. The first call costs a one-pixel render (and, only when that fails in this
    process, a child Python process per backend).
    """
    try:
        return rendering_backend() is not None
    except Exception:  # e.g. a broken interpreter for the child: unavailable, not a crash
        return False


def rendering_backend() -> tuple[Backend, bool] | None:
    """``(backend, isolated)`` that :func:`render_video` would use by default, or None if none works."""
    probe = _inprocess_probe()
    if probe.backend is not None:
        return probe.backend, False
    child = _child_probe()
    return (child.backend, True) if child.backend is not None else None


def _unavailable(probes: Sequence[_Probe]) -> RenderingUnavailableError:
    reasons = [r for p in probes for r in p.reasons]
    return RenderingUnavailableError(
        "offscreen rendering is unavailable: no OpenGL context could be created ("
        + "; ".join(reasons) + f"); {ENABLE_HINT}", reasons=reasons)


def _pick_backend(isolate: bool | None) -> tuple[Backend, bool]:
    if isolate is not True:
        probe = _inprocess_probe()
        if probe.backend is not None:
            return probe.backend, False
        if isolate is False:
            raise _unavailable([probe])
    child = _child_probe()
    if child.backend is None:
        raise _unavailable([_inprocess_probe(), child] if isolate is None else [child])
    return child.backend, True


# -- the offscreen renderer -----------------------------------------------------------------------------
def _gl_context_class(backend: Backend) -> Any:
    """The backend's GLContext class, imported explicitly (independent of mujoco's own MUJOCO_GL choice)."""
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise InputError(f"unknown GL backend {backend!r}; expected one of {BACKENDS}", backend=backend)
    return GLContext


class _OffscreenRenderer:
    """``mujoco.Renderer``'s RGB path with an explicit GL backend; ``scene`` takes user geoms after update."""

    def __init__(self, model: Any, width: int, height: int, backend: Backend, max_geom: int = 10_000) -> None:
        self.model = model
        self.width, self.height = width, height
        self._gl: Any = None
        self._mjr: Any = None
        try:
            self._gl = _gl_context_class(backend)(width, height)
            self._gl.make_current()
            self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
            self.option = mujoco.MjvOption()
            self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
            if self._mjr.offWidth < width or self._mjr.offHeight < height:
                raise RenderError(f"offscreen framebuffer is {self._mjr.offWidth}x{self._mjr.offHeight}, smaller "
                                  f"than the requested {width}x{height}")
        except BaseException:
            self.close()
            raise
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def update_scene(self, data: Any, camera: Any) -> None:
        mujoco.mjv_updateScene(self.model, data, self.option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value,
                               self.scene)

    def add_sphere(self, pos: NDArray[np.float64], radius: float, rgba: NDArray[np.float32]) -> None:
        """Append a sphere to the scene's user geoms (call after :meth:`update_scene`)."""
        scene = self.scene
        if scene.ngeom >= scene.maxgeom:
            raise RenderError(f"the MuJoCo scene is full ({scene.maxgeom} geoms); draw fewer points")
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0.0, 0.0]), pos,
                            np.eye(3).ravel(), rgba)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.emission = 0.4  # keeps the colour recognisable in shadow
        scene.ngeom += 1

    def render(self) -> NDArray[np.uint8]:
        if self._mjr is None:
            raise RenderError("render() after close()")
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.ascontiguousarray(self._rgb[::-1])  # OpenGL rows run bottom-up

    def close(self) -> None:
        if self._mjr is not None:
            if self._gl is not None:
                self._gl.make_current()
            self._mjr.free()
            self._mjr = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> _OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _try_render(backend: Backend) -> str | None:
    """Render one tiny frame with ``backend``; None on success, else why not. Never raises."""
    try:
        model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom type="sphere" size="1"/></worldbody></mujoco>')
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, camera)
        with _OffscreenRenderer(model, 16, 16, backend, max_geom=16) as renderer:
            renderer.update_scene(data, camera)
            image = renderer.render()
        if image.shape != (16, 16, 3):
            return f"unexpected image shape {image.shape}"
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}".strip()
    return None


# -- encoding ----------------------------------------------------------------------------------------------
class _Writer(Protocol):
    def append(self, frame: NDArray[np.uint8]) -> None: ...

    def close(self) -> None: ...


def _ffmpeg_exe() -> str | None:
    """The ffmpeg that imageio-ffmpeg would run (``IMAGEIO_FFMPEG_EXE`` first), or None if there is none."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        exe = str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:
        return None
    return exe if os.path.isfile(exe) and os.access(exe, os.X_OK) else None


class _Mp4Writer:
    def __init__(self, path: Path, fps: float) -> None:
        import imageio.v2 as iio

        self._writer = iio.get_writer(
            str(path), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p", quality=None,
            macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"])

    def append(self, frame: NDArray[np.uint8]) -> None:
        self._writer.append_data(frame)

    def close(self) -> None:
        self._writer.close()


class _GifWriter:
    def __init__(self, path: Path, fps: float) -> None:
        self._path = path
        self._duration_ms = max(20, round(100.0 / fps) * 10)  # GIF delays are centiseconds; < 20 ms is clamped
        self._frames: list[Any] = []

    def append(self, frame: NDArray[np.uint8]) -> None:
        from PIL import Image

        self._frames.append(Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE, colors=256))

    def close(self) -> None:
        first, *rest = self._frames
        first.save(self._path, format="GIF", save_all=True, append_images=rest, duration=self._duration_ms, loop=0)
        self._frames = []


@contextmanager
def _atomic_writer(path: Path, video_format: Literal["mp4", "gif"], fps: float) -> Iterator[_Writer]:
    """A writer to a temporary file beside ``path``, moved onto ``path`` (os.replace) once complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".part.{video_format}", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        writer: _Writer = _Mp4Writer(tmp, fps) if video_format == "mp4" else _GifWriter(tmp, fps)
        try:
            yield writer
        finally:
            writer.close()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _resolve_format(path: Path, video_format: VideoFormat) -> tuple[Literal["mp4", "gif"], Path]:
    if video_format not in ("auto", "mp4", "gif"):
        raise InputError(f"video_format is {video_format!r}; expected 'auto', 'mp4' or 'gif'",
                         video_format=video_format)
    if video_format == "gif" or (video_format == "auto" and path.suffix.lower() == ".gif"):
        return "gif", path if path.suffix.lower() == ".gif" else path.with_suffix(".gif")
    if _ffmpeg_exe() is not None:
        return "mp4", path
    if video_format == "mp4":
        raise RenderError("MP4 needs ffmpeg, which was not found: pip install imageio imageio-ffmpeg (it ships an "
                          "ffmpeg binary), or set IMAGEIO_FFMPEG_EXE; or ask for video_format='gif'")
    gif = path.with_suffix(".gif")
    warnings.warn(f"ffmpeg not found (pip install imageio imageio-ffmpeg): writing an animated GIF {gif} instead "
                  f"of {path}", RuntimeWarning, stacklevel=3)
    return "gif", gif


# -- a render job (the same in this process and in a child) --------------------------------------------------
@dataclass
class _Job:
    model: Any  # a private mujoco.MjModel copy (offscreen buffer and quality already set)
    qpos: NDArray[np.float64]  # (F, nq) MuJoCo qpos
    lookat: NDArray[np.float64]  # (F, 3)
    points: NDArray[np.float64] | None  # (F, K, 3), NaN rows are not drawn
    rgba: NDArray[np.float32]  # (K, 4)
    radius: float
    distance: float
    azimuth: float
    elevation: float
    width: int
    height: int
    fps: float
    video_format: Literal["mp4", "gif"]
    path: Path

    def save(self, folder: Path) -> None:
        mujoco.mj_saveModel(self.model, str(folder / "model.mjb"), None)
        arrays: dict[str, Any] = {"qpos": self.qpos, "lookat": self.lookat, "rgba": self.rgba}
        if self.points is not None:
            arrays["points"] = self.points
        np.savez(folder / "arrays.npz", **arrays)
        meta = {k: getattr(self, k) for k in ("radius", "distance", "azimuth", "elevation", "width", "height", "fps",
                                               "video_format")}
        (folder / "job.json").write_text(json.dumps({**meta, "path": str(self.path)}))

    @classmethod
    def load(cls, folder: Path) -> _Job:
        meta = json.loads((folder / "job.json").read_text())
        with np.load(folder / "arrays.npz", allow_pickle=False) as arrays:
            points = arrays["points"] if "points" in arrays.files else None
            qpos, lookat, rgba = arrays["qpos"], arrays["lookat"], arrays["rgba"]
        model = mujoco.MjModel.from_binary_path(str(folder / "model.mjb"))
        return cls(model=model, qpos=qpos, lookat=lookat, points=points, rgba=rgba,
                   **{**meta, "path": Path(meta["path"])})


def _run_job(job: _Job, backend: Backend) -> None:
    """Render every frame of ``job`` in this process and write the video atomically."""
    model = job.model
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = job.distance, job.azimuth, job.elevation
    n_points = 0 if job.points is None else job.points.shape[1]
    with (_OffscreenRenderer(model, job.width, job.height, backend, max_geom=10_000 + n_points) as renderer,
          _atomic_writer(job.path, job.video_format, job.fps) as writer):
        for i, qpos in enumerate(job.qpos):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            camera.lookat[:] = job.lookat[i]
            renderer.update_scene(data, camera)
            if job.points is not None:
                for k, point in enumerate(job.points[i]):
                    if np.all(np.isfinite(point)):
                        renderer.add_sphere(point, job.radius, job.rgba[k])
            writer.append(renderer.render())


def _child_env(backend: Backend) -> dict[str, str]:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    env["PYTHONPATH"] = os.pathsep.join([str(_IMPORT_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run_job_in_child(job: _Job, backend: Backend) -> None:
    with tempfile.TemporaryDirectory(prefix="synergy-render-") as folder:
        job.save(Path(folder))
        try:
            proc = subprocess.run([sys.executable, "-m", "pipeline.render", "--job", folder, backend],
                                  env=_child_env(backend), capture_output=True, text=True, check=False,
                                  timeout=_CHILD_TIMEOUT_S + len(job.qpos))
        except subprocess.TimeoutExpired as exc:
            raise RenderError(f"the render child process timed out after {exc.timeout:.0f} s") from None
    if proc.returncode != 0:
        raise RenderError(f"the render child process ({backend}) failed with exit code {proc.returncode}: "
                          f"{_tail(proc.stderr)}", stderr=proc.stderr)


def _tail(text: str, lines: int = 6) -> str:
    return " | ".join(line.strip() for line in text.strip().splitlines()[-lines:])


# -- inputs ---------------------------------------------------------------------------------------------------
def _as_frames(robot: Robot, frames: ArrayLike | Iterable[ArrayLike]) -> NDArray[np.float64]:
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


def _as_points(points: ArrayLike | None, n_frames: int) -> NDArray[np.float64] | None:
    if points is None:
        return None
    try:
        pts = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"points cannot be converted to floats ({exc}); expected a (T, K, 3) array [m]") from None
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[0] != n_frames:
        raise InputError(f"points has shape {pts.shape}; expected ({n_frames}, K, 3): one world position [m] per "
                         "frame and point (NaN hides a point)", shape=pts.shape)
    if np.any(np.isinf(pts)):
        raise InputError("points has infinite values; use NaN to hide a point")
    return pts


def _as_rgba(point_rgba: ArrayLike, n_points: int) -> NDArray[np.float32]:
    rgba = np.array(point_rgba, dtype=np.float32)
    if rgba.shape == (4,):
        rgba = np.tile(rgba, (n_points, 1))
    if rgba.shape != (n_points, 4) or not np.all(np.isfinite(rgba) & (rgba >= 0) & (rgba <= 1)):
        raise InputError(f"point_rgba has shape {np.shape(point_rgba)}; expected (4,) or ({n_points}, 4) colours "
                         "in [0, 1]", shape=np.shape(point_rgba))
    return rgba


def _check_size(size: Sequence[int], video_format: str) -> tuple[int, int]:
    if len(size) != 2 or not all(isinstance(s, int | np.integer) and 16 <= s <= 4096 for s in size):
        raise InputError(f"size is {size!r}; expected (width, height) in pixels, integers from 16 to 4096",
                         size=size)
    width, height = int(size[0]), int(size[1])
    if video_format == "mp4" and (width % 2 or height % 2):
        raise InputError(f"size is {width}x{height}; H.264 (yuv420p) needs an even width and height", size=size)
    return width, height


def _stride(n_frames: int, fps: float, stride: int | None, max_frames: int | None, max_fps: float | None) -> int:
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


# -- public API ------------------------------------------------------------------------------------------------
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
    camera: TrackingCamera | None = None,
    stride: int | None = None,
    max_frames: int | None = 900,
    max_fps: float | None = 30.0,
    video_format: VideoFormat = "auto",
    quality: Quality = "fast",
    isolate: bool | None = None,
) -> RenderResult:
    """Render Pinocchio configurations ``frames`` (T, nq) of ``robot`` to a video file.

    ``fps`` is the sample rate of ``frames`` [Hz]; the video plays in real time at ``fps / stride``. With
    ``stride`` None it is the smallest step that keeps the video at most ``max_fps``; either way it is raised
    so that at most ``max_frames`` frames are rendered. ``points`` (T, K, 3) [m, world] are drawn as spheres of
    ``point_radius`` and ``point_rgba`` ((4,) or (K, 4)); NaN hides a point in a frame.

    ``video_format``: "mp4" (H.264, needs imageio-ffmpeg), "gif" (Pillow) or "auto" (GIF for a ``.gif``
    path, else MP4, falling back to GIF with a warning when ffmpeg is missing). A GIF is written to
    ``path`` with the suffix ``.gif``; the returned :class:`RenderResult` has the real path. An MP4 is
    an MP4 container whatever the suffix. The file appears atomically (temporary file, then os.replace).

    ``quality`` "fast" uses a 1024² shadow map and no multisampling (about twice as fast on a CPU, slightly
    jagged edges); "full" keeps the scene's settings. ``isolate``: see the module docstring.

    Raises InputError for bad arguments, RenderingUnavailableError when no GL context can be made.
    """
    start = time.perf_counter()
    q = _as_frames(robot, frames)
    pts = _as_points(points, len(q))
    if isinstance(fps, bool) or not (isinstance(fps, numbers.Real) and np.isfinite(fps) and fps > 0):
        raise InputError(f"fps is {fps!r}; expected the positive sample rate of frames [Hz]", fps=fps)
    if quality not in ("fast", "full"):
        raise InputError(f"quality is {quality!r}; expected 'fast' or 'full'", quality=quality)
    if not (np.isfinite(point_radius) and point_radius > 0):
        raise InputError(f"point_radius is {point_radius!r}; expected a positive radius [m]")
    out_format, out_path = _resolve_format(Path(path), video_format)
    width, height = _check_size(size, out_format)
    rgba = _as_rgba(point_rgba, 0 if pts is None else pts.shape[1])
    step = _stride(len(q), float(fps), stride, max_frames, max_fps)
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
    lookat = qpos[:, :3] + offset
    if not camera.follow_height:
        lookat[:, 2] = qpos[:, 2].mean() + offset[2]
    job = _Job(model=model, qpos=qpos, lookat=lookat, points=None if pts is None else pts[keep], rgba=rgba,
               radius=float(point_radius),
               distance=float(camera.distance if camera.distance is not None else 1.8 * model.stat.extent),
               azimuth=float(camera.azimuth if camera.azimuth is not None else vis.global_.azimuth),
               elevation=float(camera.elevation if camera.elevation is not None else vis.global_.elevation),
               width=width, height=height, fps=float(fps) / step, video_format=out_format, path=out_path.resolve())

    backend, isolated = _pick_backend(isolate)
    if isolated:
        _run_job_in_child(job, backend)
    else:
        _run_job(job, backend)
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
    """Render what a :class:`Rollout` measured (``fps`` from its sample times); see :func:`render_video`."""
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


# -- child process entry point -----------------------------------------------------------------------------------
def _main(argv: list[str]) -> int:
    """``--probe BACKEND`` (exit 0 if a frame renders) or ``--job FOLDER BACKEND`` (render a saved job)."""
    if len(argv) == 2 and argv[0] == "--probe" and argv[1] in BACKENDS:
        error = _try_render(argv[1])
        if error is not None:
            print(error, file=sys.stderr)
            return 3
        return 0
    if len(argv) == 3 and argv[0] == "--job" and argv[2] in BACKENDS:
        _run_job(_Job.load(Path(argv[1])), argv[2])
        return 0
    print("usage: python -m pipeline.render (--probe BACKEND | --job FOLDER BACKEND)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
