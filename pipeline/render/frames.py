"""RGB frames of a live MuJoCo simulation (a Gymnasium env's ``render()``): offscreen GL in this process and a
free camera at a fixed distance, azimuth and elevation that looks where the caller says."""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.render.backend import pick_backend
from pipeline.render.inputs import check_size
from pipeline.render.renderer import OffscreenRenderer


class FrameRenderer:
    """Renders ``data`` of ``model`` at ``size`` (width, height) [px]; None camera values take the scene's
    (distance ``1.8 * stat.extent``, azimuth and elevation from ``<visual><global>``).

    The GL context is made on the first :meth:`render` (RenderingUnavailableError, with the fix, when none can
    be made in this process); :meth:`close` frees it. The caller's model is not changed (a private copy).
    """

    def __init__(self, model: Any, size: tuple[int, int] = (320, 240), distance: float | None = None,
                 azimuth: float | None = None, elevation: float | None = None) -> None:
        self.width, self.height = check_size(size, "gif")
        self.model = copy.copy(model)
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(int(vis.offwidth), self.width), max(int(vis.offheight), self.height)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = distance if distance is not None else 1.8 * float(model.stat.extent)
        self.camera.azimuth = azimuth if azimuth is not None else float(vis.azimuth)
        self.camera.elevation = elevation if elevation is not None else float(vis.elevation)
        self._renderer: OffscreenRenderer | None = None

    def render(self, data: Any, lookat: ArrayLike) -> NDArray[np.uint8]:
        """The (height, width, 3) uint8 image of ``data`` with the camera looking at ``lookat`` [m, world]."""
        if self._renderer is None:
            backend, _ = pick_backend(isolate=False)  # a live MjData cannot be sent to a child process
            self._renderer = OffscreenRenderer(self.model, self.width, self.height, backend)
        self.camera.lookat[:] = np.asarray(lookat, dtype=float)
        self._renderer.update_scene(data, self.camera)
        return self._renderer.render()

    def close(self) -> None:
        """Free the GL context; the next :meth:`render` makes a new one."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
