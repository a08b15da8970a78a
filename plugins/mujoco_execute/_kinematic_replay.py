"""Kinematic replay: set every frame's configuration in MuJoCo (no dynamics) and check the feet.

Used to verify a retargeted trajectory geometrically: are the soles on the ground in stance, do they
sink, does the CoM stay above the support polygon (static balance)?
"""

from __future__ import annotations

import mujoco
import numpy as np

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.control.support import distance_inside, hull_of
from pipeline.errors import RobotError
from pipeline.robot.model import Robot

CONTACT_TOLERANCE = 0.002  # [m] a sole this close to the ground counts as on it


def sole_corners_many(position: np.ndarray, rotation: np.ndarray, size: tuple[float, float]) -> np.ndarray:
    """:func:`pipeline.control.support.sole_corners` of many frames at once: corners (..., 4, 3) of soles at
    ``position`` (..., 3) with ``rotation`` (..., 3, 3), the same arithmetic per frame."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    return np.asarray(position[..., None, :] + local @ np.swapaxes(rotation, -1, -2))


def replay_kinematic(traj: RobotTrajectory, robot: Robot) -> Rollout:
    """Every frame's configuration set and its kinematics and CoM computed (one ``mj_kinematics`` + ``mj_comPos``
    per frame, the readings copied into arrays allocated once); the sole corners of all frames then come in one
    vectorised call, and the support margin is the CoM's signed distance inside the hull of the soles within
    ``CONTACT_TOLERANCE`` of the ground (the hull recomputed only when those corners change; hull and distance on
    Python floats, :func:`pipeline.control.support.hull_of`)."""
    m = robot.mj_model
    d = mujoco.MjData(m)
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.description.base_body)
    n = traj.n_frames
    robot.q(traj.base_pos[0], traj.base_quat[0], traj.joint_pos[0])  # checks the joint count (RobotError)
    qpos = np.hstack([np.asarray(traj.base_pos, dtype=float), np.asarray(traj.base_quat, dtype=float),
                      np.asarray(traj.joint_pos, dtype=float)])  # MuJoCo order: base, quaternion w x y z, joints
    com = np.empty((n, 3))
    site_pos = np.empty((n, 2, 3))
    site_mat = np.empty((n, 2, 9))
    feet = robot.description.feet
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name) for name in (feet.left_sole_site,
                                                                               feet.right_sole_site)]
    if base < 0 or min(sites) < 0:
        raise RobotError(f"{robot.description.scene}: no base body {robot.description.base_body!r} or sole sites "
                         f"{feet.left_sole_site!r}, {feet.right_sole_site!r} (named in robot.toml)")
    for t in range(n):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com[t] = d.subtree_com[base]
        site_pos[t] = d.site_xpos[sites]
        site_mat[t] = d.site_xmat[sites]
    corners = sole_corners_many(site_pos, site_mat.reshape(n, 2, 3, 3), feet.sole_size)
    lowest = corners[..., 2].min(axis=2)  # (n, 2)
    contacts = lowest < CONTACT_TOLERANCE
    margin = np.full(n, np.nan)
    key: list[list[float]] | None = None
    hull: list[tuple[float, float]] = []
    corner_xy, com_xy, touching = corners[..., :2].tolist(), com[:, :2].tolist(), contacts.tolist()
    for t in np.flatnonzero(contacts.any(axis=1)).tolist():
        support = [p for side in (0, 1) if touching[t][side] for p in corner_xy[t][side]]
        if support != key:  # the hull of the last frame's corners when they are the same
            key, hull = support, hull_of(support)
        margin[t] = distance_inside(com_xy[t][0], com_xy[t][1], hull)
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
