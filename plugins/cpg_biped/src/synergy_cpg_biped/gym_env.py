"""A Gymnasium environment over :class:`~synergy_cpg_biped.walker.Walker` (optional extra ``gym``).

Observation: the hip states x (4,) of ch. 3.4.1 [rad, rad/s]; action: the feedback controller's output a (4,)
(eq. 3.4 squashes it, so any real value is allowed); reward: r of eq. 3.23 per learning step (a rate: multiply by
``dt`` for the accumulated reward of Fig. 3.5); ``terminated`` when the 0.5 s punishment after a fall has run out,
``truncated`` at ``trial_seconds``. ``reset(seed=...)`` draws the initial speed from U(0.05, 0.2) m/s.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from synergy_cpg_biped.walker import Walker, WalkerParams

FloatArray = NDArray[np.float64]


class CPGBipedEnv(gym.Env[FloatArray, FloatArray]):
    def __init__(self, params: WalkerParams | None = None) -> None:
        self.walker = Walker(params)
        self.dt = self.walker.dt
        self.metadata = {"render_modes": []}
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        self.action_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        x = self.walker.reset(self.np_random)
        return x, {"v0": float(self.walker.data.qvel[0])}

    def step(self, action: FloatArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        x, r, done = self.walker.advance(np.asarray(action, dtype=np.float64))
        fell = self.walker.fell
        return x, float(r), bool(done and fell), bool(done and not fell), {"fell": fell, "time": self.walker.time}
