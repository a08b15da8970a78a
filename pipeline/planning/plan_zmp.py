"""Dynamic feasibility of a planned walk before it is played: the multibody ZMP of its frames against the soles.

The cart-table ZMP of a footstep plan's CoM is inside the support by construction (preview control), but it
leaves out the limbs' angular momentum: fast arm and waist motion moves the full-body ZMP. For the planned
configurations ``q_t`` (velocities by central differences of ``q``, Pinocchio's centroidal momentum ``L`` about
the CoM, its rate and the CoM acceleration by finite differences) the ZMP on flat ground is::

    f_z = m (z̈ + g),   p_x = x − (m z ẍ + L̇_y) / f_z,   p_y = y − (m z ÿ − L̇_x) / f_z

(the same formula the executor's tests check the contact ZMP against). In single support it is *inside* when it
lies in the stance sole's rectangle (the robot's ``feet.sole_size`` about the planned sole centre, turned by the
sole's yaw) shrunk by ``margin`` on every side; :func:`single_support_inside` is the share of single-support
frames where it is. Double-support frames are not counted (their support is the hull of both soles, which a
ZMP of a walk rarely leaves).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.artifacts import RobotTrajectory
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.planning.footstep_gait import Gait
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


def multibody_zmp(robot: Robot, traj: RobotTrajectory) -> Vec:
    """(T, 2) [m] the multibody ZMP of the module docstring for every frame of ``traj`` (T >= 3 frames)."""
    m, d = robot.model, robot.model.createData()
    dt = 1.0 / traj.rate
    qs = [robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]) for t in range(traj.n_frames)]
    n = len(qs)
    com = np.empty((n, 3))
    momentum = np.empty((n, 3))
    for t in range(n):
        v = pin.difference(m, qs[max(t - 1, 0)], qs[min(t + 1, n - 1)]) / ((min(t + 1, n - 1) - max(t - 1, 0)) * dt)
        momentum[t] = np.array(pin.computeCentroidalMomentum(m, d, qs[t], v).angular)
        com[t] = d.com[0]
    dl = np.asarray(np.gradient(momentum, dt, axis=0))
    acc = np.asarray(np.gradient(np.gradient(com, dt, axis=0), dt, axis=0))
    mass = robot.mass
    fz = mass * (acc[:, 2] + GRAVITY)
    lever = mass * com[:, 2]
    return np.stack([com[:, 0] - (lever * acc[:, 0] + dl[:, 1]) / fz,
                     com[:, 1] - (lever * acc[:, 1] - dl[:, 0]) / fz], axis=1)


def inside_stance_sole(zmp: Vec, gait: Gait, sole_size: tuple[float, float], margin: float) -> NDArray[np.bool_]:
    """(T,) whether ``zmp`` (T, 2) is inside the stance sole shrunk by ``margin`` [m], at single-support frames
    (False elsewhere)."""
    single = gait.contacts.sum(axis=1) == 1
    side = np.argmax(gait.contacts, axis=1)
    rows = np.arange(len(zmp))
    rel = zmp - gait.sole_pos[rows, side, :2]
    yaw = gait.sole_yaw[rows, side]
    c, s = np.cos(yaw), np.sin(yaw)
    along, across = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
    inside = (np.abs(along) <= sole_size[0] / 2 - margin) & (np.abs(across) <= sole_size[1] / 2 - margin)
    return np.asarray(single & inside)


def single_support_inside(zmp: Vec, gait: Gait, sole_size: tuple[float, float], margin: float) -> float:
    """The share of single-support frames whose ``zmp`` is inside the shrunk stance sole (1.0 with none)."""
    single = gait.contacts.sum(axis=1) == 1
    if not single.any():
        return 1.0
    return float(inside_stance_sole(zmp, gait, sole_size, margin)[single].mean())
