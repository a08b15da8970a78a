"""Offscreen video of robot motion: MuJoCo renders, imageio-ffmpeg writes H.264 MP4 (Pillow GIF as fallback).

Use :func:`rendering_available` first, then :func:`render_video` (Pinocchio configurations),
:func:`render_trajectory` (a :class:`~pipeline.artifacts.RobotTrajectory`) or :func:`render_rollout`
(a :class:`~pipeline.artifacts.Rollout`). Extra world points (e.g. scaled marker targets) are drawn as
small spheres, a :class:`StickFigure` (the scaled human) beside the robot, the time stamp into each frame;
a free camera follows the pelvis at a fixed distance, azimuth and elevation.

Modules: :mod:`.backend` (which GL backend, availability, errors), :mod:`.renderer` (the offscreen MuJoCo
renderer), :mod:`.writers` (MP4 / GIF), :mod:`.overlay` (the time stamp), :mod:`.job` (one video's frames, in
this process or a child), :mod:`.inputs` (argument checks), :mod:`.video` (the functions above) and
:mod:`.frames` (frames of a live simulation, for Gymnasium's ``render_mode="rgb_array"``).

How the OpenGL backend is chosen (``MUJOCO_GL``)
------------------------------------------------
Importing this package changes nothing: it neither sets ``MUJOCO_GL`` nor imports ``mujoco``
(:class:`FrameRenderer` and :class:`OffscreenRenderer`, which need mujoco, load when first used). MuJoCo reads
``MUJOCO_GL`` once, when ``mujoco`` is first imported, and ``mujoco.Renderer`` is bound to that choice (GLFW
when unset, which needs a display). The backend is chosen when rendering is first requested:

1. :func:`choose_gl_backend` (called by :func:`rendering_available`, :func:`rendering_backend`, every render
   and the first use of :class:`FrameRenderer` or :class:`OffscreenRenderer`, each time before this package
   imports mujoco) does ``os.environ.setdefault("MUJOCO_GL", ...)``
   with ``egl`` (or ``osmesa`` when only libOSMesa is found), only if mujoco is not imported yet. A value you
   set yourself wins. Calling it before anything imports mujoco therefore also makes ``mujoco.Renderer``
   headless for the rest of the process.
2. Rendering never relies on that choice: it makes its GL context from the backend module directly
   (``mujoco.egl.GLContext``, then ``mujoco.osmesa.GLContext``; the one named in ``MUJOCO_GL`` first), so
   it renders in-process even when mujoco was imported earlier with another or no ``MUJOCO_GL``.
3. When no context can be made in this process (PyOpenGL already bound to another platform, e.g.
   ``PYOPENGL_PLATFORM=glx``, or a GL library that refuses), it renders in a child Python process started
   with a clean ``MUJOCO_GL``/``PYOPENGL_PLATFORM``: the parent sends the compiled model (MJB) and the
   frames, the child writes the video. ``isolate=True`` forces that path; ``isolate=False`` forbids it.

On a machine without a GPU, Mesa's EGL (llvmpipe) renders on the CPU; OSMesa needs Debian's ``libosmesa6``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from pipeline.render.backend import (
    BACKENDS,
    ENABLE_HINT,
    Backend,
    RenderError,
    RenderingUnavailableError,
    choose_gl_backend,
    rendering_available,
    rendering_backend,
)
from pipeline.render.video import (
    DEFAULT_FIGURE_RGBA,
    DEFAULT_POINT_RGBA,
    HUMAN_BONES,
    RenderResult,
    StickFigure,
    TrackingCamera,
    bones_between,
    render_rollout,
    render_trajectory,
    render_video,
)
from pipeline.render.writers import VideoFormat

if TYPE_CHECKING:
    from pipeline.render.frames import FrameRenderer
    from pipeline.render.renderer import OffscreenRenderer

_NEEDS_MUJOCO = {"FrameRenderer": "pipeline.render.frames", "OffscreenRenderer": "pipeline.render.renderer"}


def __getattr__(name: str) -> Any:
    """The classes that import mujoco, loaded on first use (so that importing this package does not)."""
    module = _NEEDS_MUJOCO.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    choose_gl_backend()
    return getattr(importlib.import_module(module), name)


__all__ = [
    "BACKENDS",
    "DEFAULT_FIGURE_RGBA",
    "DEFAULT_POINT_RGBA",
    "ENABLE_HINT",
    "HUMAN_BONES",
    "Backend",
    "FrameRenderer",
    "OffscreenRenderer",
    "RenderError",
    "RenderResult",
    "RenderingUnavailableError",
    "StickFigure",
    "TrackingCamera",
    "VideoFormat",
    "bones_between",
    "choose_gl_backend",
    "render_rollout",
    "render_trajectory",
    "render_video",
    "rendering_available",
    "rendering_backend",
]
