"""Kinematic replay: set every frame's configuration in MuJoCo (no dynamics) and check the feet.

Used to verify a retargeted trajectory geometrically: are the soles on the ground in stance, do they
sink, does the CoM stay above the support polygon (static balance)?
"""

from __future__ import annotations

import mujoco
import numpy as np

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.control.support import convex_hull, signed_distance
from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation

CONTACT_TOLERANCE = 0.002  # [m] a sole this close to the ground counts as on it


def replay_kinematic(traj: RobotTrajectory, robot: Robot) -> Rollout:
    sim = Simulation(robot)
    m, d = sim.model, sim.data
    n = traj.n_frames
    com = np.empty((n, 3))
    contacts = np.zeros((n, 2), dtype=bool)
    margin = np.full(n, np.nan)
    lowest = np.empty((n, 2))
    for t in range(n):
        d.qpos[:] = robot.mj_qpos(robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com[t] = sim.com()
        corners = [sim.sole_corners(side) for side in (0, 1)]
        lowest[t] = [c[:, 2].min() for c in corners]
        contacts[t] = lowest[t] < CONTACT_TOLERANCE
        support = [c[:, :2] for side, c in enumerate(corners) if contacts[t, side]]
        if support:
            margin[t] = signed_distance(com[t, :2], convex_hull(np.concatenate(support)))
    stats = {
        "mode": "kinematic",
        "duration_s": (n - 1) / traj.rate,
        "penetration_max_mm": float(max(0.0, -lowest.min()) * 1000),
        "feet_on_ground_fraction": float(np.mean(contacts.any(axis=1))),
        "com_over_support_fraction": float(np.mean(np.nan_to_num(margin, nan=-1.0) >= 0)),
        "min_sole_height_mm": [float(lowest[:, 0].min() * 1000), float(lowest[:, 1].min() * 1000)],
    }
    return Rollout(robot=robot.name, backend="mujoco-kinematic", joint_names=robot.joint_names,
                   time=np.arange(n) / traj.rate, joint_pos=traj.joint_pos, joint_target=traj.joint_pos,
                   base_pos=traj.base_pos, base_quat=traj.base_quat, com=com, zmp=np.full((n, 2), np.nan),
                   contacts=contacts, support_margin=margin, reward=np.zeros(n), fell=False, summary_stats=stats)
