"""A Gymnasium wrapper of the punch task (optional dependency ``gymnasium``), registered as ``synergy/Punch-v0``.

Observation ``(CoM x normalised, t)``; action: the CoM speed along the line [m/s], ``Box(−max_speed,
max_speed, (1,))``; reward and termination as :class:`plugins.punch.env.PunchEnv` (truncation at the
episode's end). The simulation is deterministic, so ``seed`` only seeds ``self.np_random``.
``render_mode="rgb_array"``: :meth:`PunchGymEnv.render` returns the scene (robot and ball) as a (240, 320, 3)
uint8 image (``render_size`` changes it), from an offscreen GL context made on the first call.

Registration: the install's ``synergy_gym.pth`` registers the id when gymnasium is imported (:mod:`synergy_gym`;
gymnasium 1.x loads no entry points), so ``gymnasium.make("synergy/Punch-v0")`` needs no other import; importing
this module also registers it (:func:`register_envs`), and gymnasium 0.26-0.29 do through the ``gymnasium.envs``
entry point. With ``SYNERGY_NO_GYM_REGISTRATION`` set, import this module first or name it in the id,
``gymnasium.make("plugins.punch.gym_env:synergy/Punch-v0")``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from pipeline.gym_envs import EnvFrames, register_env
from pipeline.resources import DEFAULT_ROBOT

if TYPE_CHECKING:
    from plugins.punch.options import PunchEnvConfig

Obs = NDArray[np.float64]
ENV_ID = "synergy/Punch-v0"


class PunchGymEnv(gym.Env[Obs, NDArray[np.float64]]):
    """HOAP-2 ball punching (dissertation 4.5) with the CoM speed along the line as the action."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium's)

    def __init__(self, settings: PunchEnvConfig | None = None, robot: str = DEFAULT_ROBOT,
                 render_mode: str | None = None, render_size: tuple[int, int] = (320, 240)) -> None:
        from pipeline.robot import load_robot
        from plugins.punch.env import PunchEnv

        self._view = EnvFrames("PunchGymEnv", render_mode, render_size, azimuth=135.0, elevation=-15.0)
        self.render_mode = render_mode
        self.task = PunchEnv(load_robot(robot), settings)
        s = self.task.settings
        self.observation_space = gym.spaces.Box(np.array([-1.0, 0.0]), np.array([0.0, s.duration]),
                                                dtype=np.float64)
        self.action_space = gym.spaces.Box(-s.max_speed, s.max_speed, (1,), dtype=np.float64)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / s.learn_dt)}  # one frame per step

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        return self.task.reset(), {}

    def step(self, action: NDArray[np.float64]) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        obs, reward, done = self.task.step(float(np.asarray(action).ravel()[0]))
        terminated = self.task.jumped or self.task.fell
        info = {"ball_momentum": self.task.ball_momentum, "hit_time": self.task.hit_time}
        return obs, reward, terminated, done and not terminated, info

    def render(self) -> NDArray[np.uint8] | None:
        """The scene as an RGB image (render_mode "rgb_array"), looking between the robot and the ball; None
        (with gymnasium's warning) when the env was made without a render mode."""
        sim = self.task.sim
        return self._view.render(sim.model, sim.data, (sim.data.qpos[:3] + sim.data.xpos[sim.ball_body]) / 2)

    def close(self) -> None:
        self._view.close()


def register_envs() -> None:
    """Register ``synergy/Punch-v0`` with Gymnasium (once; the env module is imported only by ``make``)."""
    register_env(ENV_ID, "plugins.punch.gym_env:PunchGymEnv")


register_envs()
