"""What Synergy's Gymnasium environments share: registering an id once, and ``render_mode="rgb_array"``.

:func:`register_env` is what each env module calls on import. :class:`EnvFrames` is an env's rendering: it checks
the render mode when the env is made (InputError), makes the offscreen :class:`~pipeline.render.frames.FrameRenderer`
on the first :meth:`EnvFrames.render` and frees it on :meth:`EnvFrames.close` (the env's ``close()``). Used by
``plugins/punch/gym_env.py`` and ``synergy_cpg_biped/gym_env.py``; gymnasium is an optional dependency, so it is
imported only when an id is registered or a render is asked for without a render mode.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError

if TYPE_CHECKING:
    from pipeline.render.frames import FrameRenderer

RENDER_MODES = ("rgb_array",)
"""The render modes every Synergy env offers (besides None)."""


def register_env(env_id: str, entry_point: str) -> None:
    """Register ``env_id`` with Gymnasium as ``entry_point`` ("module:Class"), unless it is registered already
    (the env module is imported only by ``gymnasium.make``)."""
    from gymnasium.envs.registration import register, registry  # gymnasium 0.29 calls this mid-import

    if env_id not in registry:
        register(env_id, entry_point=entry_point)


class EnvFrames:
    """The images an env's ``render()`` returns, from a camera at ``camera`` (FrameRenderer's distance, azimuth,
    elevation); ``env`` names the env class in messages."""

    def __init__(self, env: str, render_mode: str | None, size: tuple[int, int] = (320, 240),
                 **camera: float) -> None:
        if render_mode not in (None, *RENDER_MODES):
            raise InputError(f"{env}: render_mode = {render_mode!r}; expected None or "
                             f"{' or '.join(repr(m) for m in RENDER_MODES)}", render_mode=render_mode)
        self.env = env
        self.render_mode = render_mode
        self.size = size
        self.camera = camera
        self._frames: FrameRenderer | None = None

    def render(self, model: Any, data: Any, lookat: ArrayLike) -> NDArray[np.uint8] | None:
        """The (height, width, 3) uint8 image of ``data`` looking at ``lookat`` [m]; None, with gymnasium's warning,
        when the env was made without a render mode. The GL context is made on the first call."""
        if self.render_mode is None:
            import gymnasium as gym

            gym.logger.warn(f"{self.env}.render() without a render_mode; make it with render_mode='rgb_array'")
            return None
        if self._frames is None:
            from pipeline.render.frames import FrameRenderer

            self._frames = FrameRenderer(model, self.size, **self.camera)
        return self._frames.render(data, lookat)

    def close(self) -> None:
        """Free the GL context (if one was made); a later render makes a new one."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
