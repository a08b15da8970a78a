"""The offscreen MuJoCo renderer: an explicit GL context (EGL or OSMesa), a scene that takes extra geoms
(spheres, capsules) after each update, and RGB frames read back top-down."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from pipeline.errors import InputError
from pipeline.render.backend import BACKENDS, Backend, RenderError


def gl_context_class(backend: Backend) -> Any:
    """The backend's GLContext class, imported explicitly (independent of mujoco's own MUJOCO_GL choice)."""
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise InputError(f"unknown GL backend {backend!r}; expected one of {BACKENDS}", backend=backend)
    return GLContext


class OffscreenRenderer:
    """``mujoco.Renderer``'s RGB path with an explicit GL backend; ``scene`` takes user geoms after update."""

    def __init__(self, model: Any, width: int, height: int, backend: Backend, max_geom: int = 10_000) -> None:
        self.model = model
        self.width, self.height = width, height
        self._gl: Any = None
        self._mjr: Any = None
        try:
            self._gl = gl_context_class(backend)(width, height)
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
        """Rebuild the scene from ``data`` seen by ``camera`` (every category; the user geoms are cleared)."""
        mujoco.mjv_updateScene(self.model, data, self.option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value,
                               self.scene)

    def _next_geom(self) -> Any:
        scene = self.scene
        if scene.ngeom >= scene.maxgeom:
            raise RenderError(f"the MuJoCo scene is full ({scene.maxgeom} geoms); draw fewer points")
        return scene.geoms[scene.ngeom]

    def _commit(self, geom: Any) -> None:
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.emission = 0.4  # keeps the colour recognisable in shadow
        self.scene.ngeom += 1

    def add_sphere(self, pos: NDArray[np.float64], radius: float, rgba: NDArray[np.float32]) -> None:
        """Append a sphere to the scene's user geoms (call after :meth:`update_scene`)."""
        geom = self._next_geom()
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0.0, 0.0]), pos,
                            np.eye(3).ravel(), rgba)
        self._commit(geom)

    def add_capsule(self, start: NDArray[np.float64], end: NDArray[np.float64], radius: float,
                    rgba: NDArray[np.float32]) -> None:
        """Append a capsule from ``start`` to ``end`` [m, world] (a stick figure's bone); after :meth:`update_scene`."""
        geom = self._next_geom()
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(start, dtype=np.float64),
                             np.asarray(end, dtype=np.float64))
        self._commit(geom)

    def render(self) -> NDArray[np.uint8]:
        """The scene as a (height, width, 3) uint8 image, top row first (a new array each call)."""
        if self._mjr is None:
            raise RenderError("render() after close()")
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.ascontiguousarray(self._rgb[::-1])  # OpenGL rows run bottom-up

    def close(self) -> None:
        """Free the MuJoCo render context and the GL context; idempotent."""
        if self._mjr is not None:
            if self._gl is not None:
                self._gl.make_current()
            self._mjr.free()
            self._mjr = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def try_render(backend: Backend) -> str | None:
    """Render one tiny frame with ``backend``; None on success, else why not. Never raises."""
    try:
        model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom type="sphere" size="1"/></worldbody></mujoco>')
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, camera)
        with OffscreenRenderer(model, 16, 16, backend, max_geom=16) as renderer:
            renderer.update_scene(data, camera)
            image = renderer.render()
        if image.shape != (16, 16, 3):
            return f"unexpected image shape {image.shape}"
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}".strip()
    return None

