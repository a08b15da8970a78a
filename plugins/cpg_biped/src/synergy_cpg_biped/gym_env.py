"""A Gymnasium environment over :class:`~synergy_cpg_biped.walker.Walker` (optional extra ``gym``), registered as
``synergy/CPGBiped-v0``.

Observation: the hip states x (4,) of ch. 3.4.1 (thigh angles from the vertical [rad] and their rates [rad/s]),
bounded by :data:`OBS_HIGH`: while the walker is up, |hip| <= 1.2 rad (the joint range) and |pitch| <= the fall
pitch keep each angle within ±2.3 rad, and no random-action trial reached 20 rad/s; the observation is clipped to
the bounds (only a body tumbling during the 0.5 s punishment after a fall gets there). Action: the feedback controller's
output a (4,) (eq. 3.4 squashes it with atan, so any real value is allowed: the action space stays unbounded);
reward: r of eq. 3.23 per learning step (a rate: multiply by ``dt`` for the accumulated reward of Fig. 3.5);
``terminated`` when the punishment after a fall has run out, ``truncated`` at ``trial_seconds``.
``reset(seed=...)`` draws the initial speed from U(0.05, 0.2) m/s. ``render_mode="rgb_array"``: a side view
following the body, (240, 320, 3) uint8 (``render_size`` changes it).

Registration: synergy's ``synergy_gym.pth`` registers the id when gymnasium is imported and this distribution is
installed (:mod:`synergy_gym`; gymnasium 1.x loads no entry points), so ``gymnasium.make("synergy/CPGBiped-v0")``
needs no other import; importing this module also registers it (:func:`register_envs`), and gymnasium 0.26-0.29 do
through the ``gymnasium.envs`` entry point. With ``SYNERGY_NO_GYM_REGISTRATION`` set, import this module first or
name it in the id, ``gymnasium.make("synergy_cpg_biped.gym_env:synergy/CPGBiped-v0")``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from pipeline.gym_envs import EnvFrames, register_env

if TYPE_CHECKING:
    from synergy_cpg_biped.walker import WalkerParams

FloatArray = NDArray[np.float64]
ENV_ID = "synergy/CPGBiped-v0"
OBS_HIGH = np.array([math.pi, 50.0, math.pi, 50.0])
"""Bounds of the observation (angle [rad], rate [rad/s], angle, rate): ±π holds the ±2.3 rad a walker that is up
can reach; 50 rad/s is 2.7 times the fastest rate in 30 random-action trials (18.6 rad/s, 14.7 while up)."""


class CPGBipedEnv(gym.Env[FloatArray, FloatArray]):
    """The walking trial as a Gymnasium environment, one step per learning step (module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium's)

    def __init__(self, params: WalkerParams | None = None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (320, 240)) -> None:
        from synergy_cpg_biped.walker import Walker

        self._view = EnvFrames("CPGBipedEnv", render_mode, render_size, distance=1.6, azimuth=90.0, elevation=-10.0)
        self.render_mode = render_mode
        self.walker = Walker(params)
        self.dt = self.walker.dt
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}  # one frame per step
        self.observation_space = spaces.Box(-OBS_HIGH, OBS_HIGH, dtype=np.float64)
        self.action_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        x = self.walker.reset(self.np_random)
        return np.clip(x, -OBS_HIGH, OBS_HIGH), {"v0": float(self.walker.data.qvel[0])}

    def step(self, action: FloatArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        x, r, done = self.walker.advance(np.asarray(action, dtype=np.float64))
        fell = self.walker.fell
        obs = np.clip(x, -OBS_HIGH, OBS_HIGH)
        return obs, float(r), bool(done and fell), bool(done and not fell), {"fell": fell, "time": self.walker.time}

    def render(self) -> NDArray[np.uint8] | None:
        """A side view following the body (render_mode "rgb_array"); None (with a warning) without a render mode."""
        data = self.walker.data
        return self._view.render(self.walker.model, data, [float(data.qpos[0]), 0.0, 0.25])

    def close(self) -> None:
        self._view.close()


def register_envs() -> None:
    """Register ``synergy/CPGBiped-v0`` with Gymnasium (once; the env module is imported only by ``make``)."""
    register_env(ENV_ID, "synergy_cpg_biped.gym_env:CPGBipedEnv")


register_envs()
