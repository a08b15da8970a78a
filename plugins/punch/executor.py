"""``punch`` executor: the learned CoM policy's mean action (or the robot's shipped one), run once in MuJoCo; the
ball momentum it gives."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.config import option_error
from pipeline.errors import InputError
from pipeline.stages import Executor, StageContext
from pipeline.video_options import check_video_options
from plugins.punch.learner import TASK, evaluate, learner_config

if TYPE_CHECKING:  # the task pulls MuJoCo and Pinocchio: imported where it runs
    from plugins.punch.env import PunchEnv


@dataclass(frozen=True)
class PunchExecutorConfig:
    physics_dt: float = 0.0
    """[s] MuJoCo step; 0 uses the one the policy was learned with."""
    plot: bool = True
    """Write com_reference.png beside the artifact."""
    video: bool = True
    """Write punch.mp4 (offscreen MuJoCo, the ball drawn as a sphere) beside the artifact."""
    video_width: int = 320
    """[px] punch.mp4's width (even, 16 to 4096)."""
    video_height: int = 240
    """[px] punch.mp4's height (even, 16 to 4096)."""
    video_fps: float = 30.0
    """[Hz] punch.mp4's highest frame rate (the control steps are strided down to it; it plays in real time)."""
    shipped_policy: bool = False
    """Run the robot's shipped policy (``models/<robot>/punch_policy/``, learned by benchmarks/punch.py's 5-seed
    study; :mod:`plugins.punch.shipped`) instead of the input policy, which is still checked; the summary's
    ``executed`` says which ran, and ``input_policy_momentum_kg_m_s`` gives the input's own learned momentum."""

    def __post_init__(self) -> None:
        if not self.physics_dt >= 0:
            raise option_error("physics_dt", self.physics_dt, "must be >= 0 s (0: the policy's own)")
        check_video_options("execute", self.video_width, self.video_height, self.video_fps)


def rollout_from(env: PunchEnv, ret: float) -> Rollout:
    """A Rollout of an episode recorded by ``env`` (one sample per control step)."""
    rec = env.record
    if rec is None:
        raise ValueError("rollout_from needs an episode run with record=True")
    robot = env.robot
    base = np.array(rec.base)
    com = np.array(rec.com)
    stats = {
        "ball_momentum_kg_m_s": env.ball_momentum,
        "ball_speed_max_m_s": env.max_ball_speed,
        "hit_time_s": env.hit_time,
        "return": ret,
        "jumped": env.jumped,
        "fell": env.fell,
        "duration_s": float(rec.t[-1]),
        "physics_dt_s": env.settings.physics_dt,
        "com_x_travel_m": float(com[:, 0].max() - com[:, 0].min()),
        "com_ref_tracking_max_m": float(np.abs(com - np.array(rec.com_ref))[:, :2].max()),
    }
    if env.space is not None:  # how far the non-arm joint targets left span(W) (joint-limit clipping)
        targets = np.array(rec.targets)
        stats["space_residual_rad"] = env.space.residual((targets - targets[0]) * (env.space.basis.any(axis=1)))
    reward = np.zeros(len(rec.t))
    return Rollout(robot=robot.name, backend="mujoco", joint_names=robot.joint_names, time=np.array(rec.t),
                   joint_pos=np.array(rec.joints), joint_target=np.array(rec.targets), base_pos=base[:, :3],
                   base_quat=base[:, 3:7], com=com, zmp=np.array(rec.zmp), contacts=np.array(rec.contacts, bool),
                   support_margin=np.array(rec.margin), reward=reward, fell=env.fell or env.jumped,
                   summary_stats=stats)


class PunchExecutor(Executor):
    """Run a learned punch policy (mean action) once in MuJoCo; report the ball momentum, CoM, ZMP, falls."""

    name = "punch"
    version = "0.4.0"
    accepts = ("policy",)
    input_required = True
    Config = PunchExecutorConfig
    config: PunchExecutorConfig

    @classmethod
    def reads(cls, options: PunchExecutorConfig, robot: str) -> tuple[Path, ...]:
        """With ``shipped_policy``, the files of the robot's shipped policy folder (a retrained policy put there
        reruns the stage on ``--resume``); else none."""
        if not options.shipped_policy:
            return ()
        from pipeline.robot.description import find_robot
        from plugins.punch.shipped import FOLDER

        folder = find_robot(robot).parent / FOLDER
        if not folder.is_dir():
            return (folder / "meta.json",)
        return tuple(sorted(p for p in folder.iterdir() if p.is_file() and p.suffix != ".md"))  # not its README

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        if not isinstance(item, Policy) or item.task != TASK:
            got = f"a {item.task!r} policy" if isinstance(item, Policy) else type(item).__name__
            raise InputError(f"[execute] punch runs a policy of task 'punch' (from the punch learner); got {got}")
        if item.robot != ctx.robot.name:
            raise InputError(f"[execute] the policy is for robot {item.robot!r}, the run's robot is "
                             f"{ctx.robot.name!r}; set [run] robot = {item.robot!r}", robot=item.robot)
        from plugins.punch.controller import SpaceBasis

        input_policy, executed = item, (f"the input policy: {item.algorithm}, {len(item.learning_curve)} episodes, "
                                        f"seed {item.seed}")
        shipped = None
        if self.config.shipped_policy:
            from plugins.punch.shipped import load_shipped

            shipped = load_shipped(ctx.robot)
            item = shipped.policy
        layout = item.config.get("theta_layout", {}).get("actor")
        if layout is None:
            raise InputError("[execute] punch: the policy's config lacks theta_layout; relearn it with "
                             "the punch learner")
        settings = learner_config(item).env
        if self.config.physics_dt > 0:
            settings = dataclasses.replace(settings, physics_dt=self.config.physics_dt)
        actor = np.asarray(item.theta[layout[0]: layout[1]], dtype=float)
        space_dict = item.config.get("space")
        space = SpaceBasis.from_dict(dict(space_dict)) if space_dict else None
        env, ret = evaluate(ctx.robot, settings, actor, record=True, space=space)
        rollout = rollout_from(env, ret)
        if shipped is not None:
            executed = shipped.describe(env.ball_momentum)
        stats = {**rollout.summary_stats, "executed": executed,
                 "input_policy_momentum_kg_m_s": input_policy.config.get("learned_momentum")}
        rollout = dataclasses.replace(rollout, summary_stats=stats)
        if self.config.plot and (p := ctx.extra_path("com_reference.png")) is not None and env.record is not None:
            from plugins.punch.plots import plot_com_reference

            plot_com_reference(env.record, p)
        if self.config.video and (p := ctx.extra_path("punch.mp4")) is not None and env.record is not None:
            from pipeline.render import render_rollout, rendering_available

            if rendering_available():
                balls = np.array(env.record.ball_pos)[:, None, :]
                cfg = self.config
                render_rollout(ctx.robot, rollout, p, points=balls, point_radius=env.ball.radius,
                               point_rgba=(0.9, 0.2, 0.1, 1.0), size=(cfg.video_width, cfg.video_height),
                               max_fps=cfg.video_fps)
            else:
                why = "not written: no offscreen OpenGL (set MUJOCO_GL=egl or install libosmesa6)"
                rollout = dataclasses.replace(rollout, summary_stats={**rollout.summary_stats, "video": why})
        return rollout
