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

import ctypes.util
import os
import sys

if "mujoco" not in sys.modules:  # must precede `import mujoco` to matter; a user's MUJOCO_GL wins
    _GL_DEFAULT = "egl" if ctypes.util.find_library("EGL") else "osmesa" if ctypes.util.find_library("OSMesa") else ""
    if _GL_DEFAULT:
        os.environ.setdefault("MUJOCO_GL", _GL_DEFAULT)

from pipeline.render.backend import (
    BACKENDS,
    ENABLE_HINT,
    Backend,
    RenderError,
    RenderingUnavailableError,
    rendering_available,
    rendering_backend,
)
from pipeline.render.frames import FrameRenderer
from pipeline.render.renderer import OffscreenRenderer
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
    "render_rollout",
    "render_trajectory",
    "render_video",
    "rendering_available",
    "rendering_backend",
]
