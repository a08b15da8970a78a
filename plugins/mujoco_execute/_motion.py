"""What the mujoco executor plays for a trajectory: retimed, then balanced as ``[execute] balance`` says.

1. Retiming: the trajectory's rate is divided by the time scale (``time_scale``, or with ``time_scaling =
   "froude"`` ``sqrt(root_ratio)`` of the retarget report).
2. ``balance = "footsteps"``: the walk regenerated from its footsteps (:func:`pipeline.planning.footstep_plan.
   plan_footsteps`); ``"zmp"``: the retimed trajectory, its ends held for ``lead_in``, re-planned so its ZMP
   stays inside the shrunk support polygon (:func:`pipeline.planning.balance.plan_balance`); ``"off"``: as is.
   A planned motion's servo targets are its joint angles plus the compliance offsets (clipped to the limits);
   the planned angles themselves are what the servos should reach (``desired``). A footstep walk is played
   with the plan's CoM feedback (:class:`pipeline.planning.com_feedback.ComFeedback`, gain
   ``footsteps.feedback_gain``, the CoM shift clipped to the sole's width), inside the leg stiffness feedback
   when it boosts a leg joint (:class:`pipeline.planning.leg_stiffness.LegStiffness`; ``footsteps.leg_stiffness``,
   "auto" by default: only servos softer than 3 times the single-support pendulum); ``footsteps.upper_body``,
   ``footsteps.step_scale`` and ``footsteps.toe_out`` "auto" are decided from the plan
   (:mod:`pipeline.planning.footstep_auto`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline.artifacts import RobotTrajectory
from pipeline.errors import InputError
from pipeline.robot.gait_metrics import travel
from pipeline.robot.model import Robot

if TYPE_CHECKING:
    from pipeline.planning.com_feedback import ComFeedback
    from pipeline.planning.leg_stiffness import LegStiffness
    from plugins.mujoco_execute import MujocoExecutorConfig


@dataclass(frozen=True)
class Motion:
    """Servo targets to play and what they stand for."""

    trajectory: RobotTrajectory
    """The servo targets (joint_pos) at their rate, and the base pose the playback starts from."""
    desired: np.ndarray | None
    """(T, n) [rad] the angles the servos should reach when the targets are offset from them, else None."""
    stats: dict[str, Any]
    """The executor's figures of the plan (balance, time scale, lead-in, the plan's own stats, reference travel)."""
    feedback: ComFeedback | LegStiffness | None = None
    """The balance feedback to play it with (balance = "footsteps"), else None."""


def plan_motion(cfg: MujocoExecutorConfig, robot: Robot, item: RobotTrajectory, kp: np.ndarray) -> Motion:
    """The motion the executor plays for ``item`` (module docstring); ``kp`` (n,) [N·m/rad] servo stiffness."""
    scale = time_scale(cfg, item)
    played = dataclasses.replace(item, rate=item.rate / scale)
    stats: dict[str, Any] = {"balance": cfg.balance}
    desired: np.ndarray | None = None
    feedback: ComFeedback | LegStiffness | None = None
    if cfg.balance == "footsteps":
        played, desired, stats["balance_plan"], feedback = _footsteps(cfg, robot, item, kp, scale)
        stats["lead_in_s"] = cfg.lead_in
        stats["feedback_gain"] = cfg.footsteps.feedback_gain
        stats["leg_stiffness"] = cfg.footsteps.leg_stiffness
        stats["upper_body"] = stats["balance_plan"]["upper_body"]
        stats["upper_body_scale"] = stats["balance_plan"]["upper_body_scale"]
        stats["step_scale"] = stats["balance_plan"]["step_scale"]
        stats["toe_out"] = stats["balance_plan"]["toe_out"]
    stats["time_scale"] = scale
    stats["time_scaling"] = cfg.time_scaling
    if cfg.balance == "zmp":
        played, desired, stats["balance_plan"] = _zmp(cfg, robot, played, kp)
        stats["lead_in_s"] = cfg.lead_in
    elif cfg.balance == "off":
        stats["lead_in_s"] = 0.0
    stats["reference_travel_m"] = travel(item.base_pos).tolist()
    return Motion(trajectory=played, desired=desired, stats=stats, feedback=feedback)


def time_scale(cfg: MujocoExecutorConfig, traj: RobotTrajectory) -> float:
    """t_robot / t_demo of ``cfg`` for ``traj`` (the config's ranges were checked when it was read); raises
    InputError when ``time_scaling = "froude"`` finds no root ratio in the retarget report."""
    if cfg.time_scaling == "froude":
        ratio = traj.report.get("root_ratio")
        if not isinstance(ratio, int | float) or not ratio > 0:
            raise InputError("[execute] time_scaling = \"froude\" needs the retarget report's root_ratio "
                             f"(robot/human leg length), got {ratio!r}; retarget with `riley` or set "
                             "time_scaling = \"fixed\" and time_scale", root_ratio=ratio)
        return float(np.sqrt(ratio))
    return float(cfg.time_scale)


def _footsteps(cfg: MujocoExecutorConfig, robot: Robot, item: RobotTrajectory, kp: np.ndarray,
               scale: float) -> tuple[RobotTrajectory, np.ndarray, dict[str, Any], ComFeedback | LegStiffness | None]:
    """Servo targets, desired angles, plan stats and balance feedback (None with ``feedback_gain = 0`` and no leg
    joint boosted) of the walk regenerated from ``item``'s footsteps (its "auto" options decided,
    :func:`pipeline.planning.footstep_auto.plan_walk`)."""
    from pipeline.planning.com_feedback import ComFeedback
    from pipeline.planning.footstep_auto import plan_walk
    from pipeline.planning.footstep_plan import load_share
    from pipeline.planning.leg_stiffness import LegStiffness, auto_gains, stiffness_gains

    feet = cfg.footsteps
    steps = plan_walk(robot, item, kp, time_scale=scale, lead_in=cfg.lead_in, clearance=feet.clearance,
                      com_drop=feet.com_drop, min_double_support=feet.min_double_support,
                      step_scale=feet.step_scale, toe_off=feet.toe_off, upper_body=feet.upper_body,
                      toe_out=feet.toe_out)
    plan = steps.trajectory
    com_feedback = None if feet.feedback_gain == 0 else ComFeedback(
        rate=plan.rate, com=steps.com, sole_pos=steps.gait.sole_pos, share=load_share(steps.gait),
        sensitivity=steps.com_sensitivity, gain=feet.feedback_gain,
        max_shift=float(robot.description.feet.sole_size[1]))
    feedback: ComFeedback | LegStiffness | None = com_feedback
    height = float(steps.com[0, 2])
    gains = auto_gains(robot, kp, height) if feet.leg_stiffness == "auto" else \
        stiffness_gains(robot, kp, height, float(feet.leg_stiffness))
    steps.stats["leg_stiffness_boosted_joints"] = int(np.count_nonzero(gains))
    if gains.any():
        feedback = LegStiffness(rate=plan.rate, desired=np.asarray(plan.joint_pos), gains=gains, inner=com_feedback)
    return _offset(robot, plan, steps.servo_offsets), np.asarray(plan.joint_pos), steps.stats, feedback


def _zmp(cfg: MujocoExecutorConfig, robot: Robot, played: RobotTrajectory, kp: np.ndarray
         ) -> tuple[RobotTrajectory, np.ndarray, dict[str, Any]]:
    """Servo targets, desired angles and plan stats of the ZMP re-plan of ``played`` (its ends held)."""
    from pipeline.planning.balance import hold_ends, plan_balance

    plan = plan_balance(robot, hold_ends(played, cfg.lead_in), cfg.zmp.margin, kp)
    return _offset(robot, plan.trajectory, plan.servo_offsets), np.asarray(plan.trajectory.joint_pos), plan.stats


def _offset(robot: Robot, traj: RobotTrajectory, offsets: np.ndarray) -> RobotTrajectory:
    """``traj`` with ``offsets`` added to its joint angles, clipped to the joint limits."""
    return dataclasses.replace(traj, joint_pos=np.clip(traj.joint_pos + offsets, robot.lower, robot.upper))
