"""Footsteps of a retargeted walk: each sole's stance phases, where the sole stood and when.

A sole is in stance at a frame when it is on the ground and still: its frame (Pinocchio, the robot's sole
site) is below ``height`` [m] and its horizontal speed (central differences) below ``speed`` [m/s]; runs
shorter than ``min_stance`` [s] are dropped. Each stance becomes a :class:`Footstep` with the sole's median
position (x, y) and median yaw (heading of the sole's x axis, unwrapped) over the stance, and its
touch-down and lift-off times (retargeted feet can skate after touching down: ``speed`` admits the slow
end of it). A stance that begins at the first frame or ends at the last one is kept (the foot stood there
before or after the clip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.artifacts import RobotTrajectory
from pipeline.control.double_support import SIDES, sole_frames
from pipeline.errors import InputError
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class Footstep:
    side: int
    """0 left, 1 right."""
    x: float
    """[m] sole position, world."""
    y: float
    """[m]"""
    yaw: float
    """[rad] heading of the sole's x axis."""
    start: float
    """[s] touch-down (time of the first stance frame)."""
    end: float
    """[s] lift-off (time of the last stance frame)."""


def sole_poses(robot: Robot, traj: RobotTrajectory) -> tuple[Vec, Vec]:
    """Sole positions (T, 2, 3) [m] and yaws (T, 2) [rad, unwrapped per sole] of every frame."""
    m, d = robot.model, robot.model.createData()
    frames = [robot.frame_id(sole_frames(robot)[side]) for side in SIDES]
    pos = np.empty((traj.n_frames, 2, 3))
    yaw = np.empty((traj.n_frames, 2))
    for t in range(traj.n_frames):
        pin.framesForwardKinematics(m, d, robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        for s, f in enumerate(frames):
            pos[t, s] = d.oMf[f].translation
            rot = d.oMf[f].rotation
            yaw[t, s] = np.arctan2(rot[1, 0], rot[0, 0])
    return pos, np.unwrap(yaw, axis=0)


def extract_footsteps(robot: Robot, traj: RobotTrajectory, height: float = 0.002, speed: float = 0.2,
                      min_stance: float = 0.05) -> list[Footstep]:
    """The stance phases of both soles of ``traj``, ordered by touch-down time; see the module docstring."""
    pos, yaw = sole_poses(robot, traj)
    dt = 1.0 / traj.rate
    vel = np.linalg.norm(np.gradient(pos[..., :2], dt, axis=0), axis=-1)
    still = (pos[..., 2] < height) & (vel < speed)
    min_frames = max(1, round(min_stance * traj.rate))
    steps: list[Footstep] = []
    for s in (0, 1):
        t = 0
        while t < traj.n_frames:
            if not still[t, s]:
                t += 1
                continue
            end = t
            while end < traj.n_frames and still[end, s]:
                end += 1
            if end - t >= min_frames:
                steps.append(Footstep(side=s, x=float(np.median(pos[t:end, s, 0])),
                                      y=float(np.median(pos[t:end, s, 1])), yaw=float(np.median(yaw[t:end, s])),
                                      start=t * dt, end=(end - 1) * dt))
            t = end
    if not any(f.side == 0 for f in steps) or not any(f.side == 1 for f in steps):
        raise InputError(f"extract_footsteps: the trajectory ({traj.n_frames} frames) has no stance of the "
                         f"{'left' if not any(f.side == 0 for f in steps) else 'right'} sole (below {height} m and "
                         f"slower than {speed} m/s for {min_stance} s); it is not a walk the footstep planner can "
                         "replay, play it with balance = \"off\" or \"zmp\"", frames=traj.n_frames)
    return sorted(steps, key=lambda f: (f.start, f.side))
