"""Preflight: refuse a trajectory before anything is sent to a robot.

Checks, in order, each raising :class:`~pipeline.errors.InputError` that names the frame, the joint and the
limit: joint limits (:func:`pipeline.robot.limits.check_joint_limits`, the check the mujoco executor makes);
joint velocities and actuated joint torques, both by :mod:`pipeline.robot.feasibility` (the one definition the
retargeter also plans to, so its output passes here); and the ZMP in a MuJoCo simulation of the trajectory
under the position servos (:func:`pipeline.robot.playback.play_trajectory`, the mujoco executor's playback).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.errors import ConfigError, InputError
from pipeline.robot import feasibility
from pipeline.robot.limits import check_joint_limits
from pipeline.robot.model import Robot


@dataclass(frozen=True)
class Limits:
    velocity: feasibility.Limit  # [rad/s] every joint's (a number) or each joint's ((n,) array: robot_limits)
    effort: feasibility.Limit  # [N m] likewise
    zmp_margin: float = 0.0  # [m] the ZMP must stay at least this far inside the support polygon
    contact_height: float = 0.005  # [m] a sole this close to the ground carries load
    check_zmp: bool = True

    def __post_init__(self) -> None:
        for name in ("velocity", "effort"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not (value.size and np.all(np.isfinite(value)) and np.all(value > 0)):
                raise ConfigError(f"preflight {name} limit is {value}; it must be a finite number > 0 (set "
                                  f"{name}_limit, or [limits] {name} in robot.toml)", key=name, value=value)
        if not (math.isfinite(self.zmp_margin) and math.isfinite(self.contact_height)):
            raise ConfigError("preflight zmp_margin and contact_height must be finite", key="zmp_margin")


@dataclass
class PreflightReport:
    frames: int
    rate: float
    max_velocity: float
    max_velocity_joint: str
    max_torque: float
    max_torque_joint: str
    min_support_margin: float | None
    timings_s: dict[str, float] = field(default_factory=dict)
    simulation: Rollout | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"frames": self.frames, "rate_hz": self.rate, "max_velocity_rad_s": self.max_velocity,
                "max_velocity_joint": self.max_velocity_joint, "max_torque_nm": self.max_torque,
                "max_torque_joint": self.max_torque_joint, "min_support_margin_m": self.min_support_margin,
                "timings_s": dict(self.timings_s)}


def preflight(traj: RobotTrajectory, robot: Robot, limits: Limits) -> PreflightReport:
    """Run every check on ``traj`` (at its own rate); raise InputError on the first violation."""
    names = robot.joint_names
    timings: dict[str, float] = {}
    t = time.perf_counter()
    check_joint_limits(traj.joint_pos, robot)
    vel = np.abs(feasibility.joint_velocities(traj.joint_pos, traj.rate))
    bad = feasibility.check_velocity(traj.joint_pos, traj.rate, limits.velocity, names)
    if bad is not None:
        raise InputError(bad.message(), frame=bad.frame, joint=bad.joint, limit="velocity", value=bad.value)
    joint = int(np.unravel_index(int(np.argmax(vel)), vel.shape)[1]) if vel.size else 0
    vmax = float(vel.max()) if vel.size else 0.0
    timings["limits"] = time.perf_counter() - t
    t = time.perf_counter()
    tau = actuated_torques(traj, robot, limits.contact_height)
    timings["torques"] = time.perf_counter() - t
    bad = feasibility.check_torque(tau, limits.effort, names)
    if bad is not None:
        raise InputError(bad.message(), frame=bad.frame, joint=bad.joint, limit="torque", value=bad.value)
    joint_t = int(np.unravel_index(int(np.argmax(np.abs(tau))), tau.shape)[1]) if tau.size else 0
    tmax = float(np.abs(tau).max()) if tau.size else 0.0
    report = PreflightReport(frames=traj.n_frames, rate=traj.rate, max_velocity=vmax,
                             max_velocity_joint=names[int(joint)], max_torque=tmax,
                             max_torque_joint=names[int(joint_t)], min_support_margin=None, timings_s=timings)
    if limits.check_zmp:
        t = time.perf_counter()
        report.simulation = simulate(traj, robot)
        timings["simulation"] = time.perf_counter() - t
        report.min_support_margin = check_zmp(report.simulation, traj, limits.zmp_margin)
    return report


def actuated_torques(traj: RobotTrajectory, robot: Robot, contact_height: float = 0.005) -> np.ndarray:
    """(T, n) [N m] joint torques of the trajectory (:func:`pipeline.robot.feasibility.torques`)."""
    qs = feasibility.configurations(robot, np.asarray(traj.base_pos), np.asarray(traj.base_quat),
                                    np.asarray(traj.joint_pos))
    return feasibility.actuated_torques(robot, qs, traj.rate, contact_height)


def simulate(traj: RobotTrajectory, robot: Robot) -> Rollout:
    """The trajectory under MuJoCo position servos with a free base, recorded at its own rate (the mujoco
    executor's dynamic playback, :func:`pipeline.robot.playback.play_trajectory`)."""
    from pipeline.robot.playback import PlaybackConfig, play_trajectory

    return play_trajectory(robot, traj, PlaybackConfig(record_rate=traj.rate))


def check_zmp(sim: Rollout, traj: RobotTrajectory, min_margin: float) -> float | None:
    """Refuse when the simulated ZMP leaves the support polygon (or no sole touches, or the robot falls)."""
    margin = np.asarray(sim.support_margin)
    bad = ~(np.nan_to_num(margin, nan=-np.inf) >= min_margin)
    if np.any(bad) or sim.fell:
        i = int(np.argmax(bad)) if np.any(bad) else len(margin) - 1
        frame = min(round(float(sim.time[i]) * traj.rate), traj.n_frames - 1)
        step = np.abs(np.diff(traj.joint_pos, axis=0))[max(0, min(frame, traj.n_frames - 2))] \
            if traj.n_frames > 1 else np.zeros(len(traj.joint_names))
        joint = traj.joint_names[int(np.argmax(step))]
        m = float(margin[i])
        where = "no sole touches the ground" if not np.isfinite(m) else \
            f"the ZMP is {-m * 1000:.2f} mm outside the support polygon" if m < 0 else \
            f"the ZMP is only {m * 1000:.2f} mm inside the support polygon"
        raise InputError(f"trajectory frame {frame}: in the preflight simulation {where}, under the required "
                         f"margin {min_margin * 1000:.1f} mm{' and the robot falls' if sim.fell else ''} "
                         f"(fastest joint there: {joint}); slow the motion down or keep the CoM over the feet",
                         frame=frame, joint=joint, limit="zmp", value=float(margin[i]), fell=sim.fell)
    finite = margin[np.isfinite(margin)]
    return float(finite.min()) if len(finite) else None
