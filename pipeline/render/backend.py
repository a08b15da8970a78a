"""Which OpenGL backend renders offscreen (EGL, then OSMesa; in this process or a child), and the errors.

See the package docstring for how ``MUJOCO_GL`` is handled. Every probe is cached and never raises.
"""

from __future__ import annotations

import ctypes.util
import functools
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pipeline.errors import SynergyError

Backend = Literal["egl", "osmesa"]
BACKENDS: tuple[Backend, ...] = ("egl", "osmesa")
ENABLE_HINT = ("enable it with MUJOCO_GL=egl (Mesa EGL: apt-get install libegl1 libgl1-mesa-dri) or "
               "MUJOCO_GL=osmesa (apt-get install libosmesa6); check with pipeline.render.rendering_available()")
IMPORT_ROOT = Path(__file__).resolve().parents[2]  # holds the pipeline package: a checkout or site-packages
CHILD_TIMEOUT_S = 60.0  # probe; a render adds 1 s per frame


class RenderError(SynergyError, RuntimeError):
    """Rendering or encoding a video failed."""


class RenderingUnavailableError(RenderError):
    """No offscreen OpenGL context can be created on this machine (see :data:`ENABLE_HINT`)."""



# -- choice -------------------------------------------------------------------------------------------
def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` to a headless backend for the mujoco import to come; return the value in effect.

    Only when mujoco is not imported yet (it reads ``MUJOCO_GL`` once, at import) and ``MUJOCO_GL`` is unset:
    then ``egl`` if libEGL is found, else ``osmesa`` if libOSMesa is, else nothing is set. A value the user set
    always wins. Returns ``MUJOCO_GL`` afterwards (None when unset). Idempotent; never raises.
    """
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
        default = "egl" if ctypes.util.find_library("EGL") else "osmesa" if ctypes.util.find_library("OSMesa") else ""
        if default:
            os.environ["MUJOCO_GL"] = default
    return os.environ.get("MUJOCO_GL")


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
    choose_gl_backend()  # before the renderer imports mujoco
    from pipeline.render.renderer import try_render

    reasons: list[str] = []
    for backend in _backend_order():
        error = try_render(backend)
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
                                  env=child_env(backend), capture_output=True, text=True,
                                  timeout=CHILD_TIMEOUT_S, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            reasons.append(f"{backend} in a child process: {type(exc).__name__}: {exc}")
            continue
        if proc.returncode == 0:
            return _Probe(backend, tuple(reasons))
        reasons.append(f"{backend} in a child process: {tail(proc.stderr) or f'exit code {proc.returncode}'}")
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


def unavailable(probes: Sequence[_Probe]) -> RenderingUnavailableError:
    """The error for "no context anywhere": every probe's reasons in one line, then :data:`ENABLE_HINT`."""
    reasons = [r for p in probes for r in p.reasons]
    return RenderingUnavailableError(
        "offscreen rendering is unavailable: no OpenGL context could be created ("
        + "; ".join(reasons) + f"); {ENABLE_HINT}", reasons=reasons)


def pick_backend(isolate: bool | None) -> tuple[Backend, bool]:
    """``(backend, isolated)`` for one render: in this process unless ``isolate`` is True or no context can be
    made here (then a child process, unless ``isolate`` is False); RenderingUnavailableError with every reason."""
    choose_gl_backend()
    if isolate is not True:
        probe = _inprocess_probe()
        if probe.backend is not None:
            return probe.backend, False
        if isolate is False:
            raise unavailable([probe])
    child = _child_probe()
    if child.backend is None:
        raise unavailable([_inprocess_probe(), child] if isolate is None else [child])
    return child.backend, True


def child_env(backend: Backend) -> dict[str, str]:
    """This process's environment for a child that renders with ``backend``: ``MUJOCO_GL`` and
    ``PYOPENGL_PLATFORM`` set to it, and the folder holding ``pipeline`` first on ``PYTHONPATH``."""
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    env["PYTHONPATH"] = os.pathsep.join([str(IMPORT_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def tail(text: str, lines: int = 6) -> str:
    """The last ``lines`` lines of ``text`` (a child's stderr), stripped and joined by " | " into one line."""
    return " | ".join(line.strip() for line in text.strip().splitlines()[-lines:])

