"""Offline balance plan for the mujoco executor: a ZMP-feasible CoM for a retargeted trajectory.

From the trajectory's kinematics (Pinocchio): CoM, sole rectangles, and which soles are on the ground
(within ``CONTACT_TOLERANCE``, as the kinematic replay decides). The demonstration's cart-table ZMP (CoM
acceleration from a Savitzky–Golay fit) is moved into the support polygon shrunk by ``margin``; the CoM
whose cart-table ZMP is that reference (:func:`pipeline.control.lip_plan.com_for_zmp`) replaces the
demonstration's, realised frame by frame with the legs (soles and base orientation fixed,
:class:`pipeline.control.com_shift.ComShifter`). The joint offsets are low-pass filtered (the per-frame
solutions jump where a knee reaches its limit) and the stance sole is put back where the demonstration
has it, so the plan's CoM is recomputed from its frames and its residual reported. Swing soles turn evenly
from lift-off to touch-down. Finally the position servos' compliance is compensated: each frame's target
is offset by the static joint torque that holds it on its stance soles over the servo stiffness.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from pipeline.artifacts import RobotTrajectory
from pipeline.control.com_shift import ComShifter
from pipeline.control.double_support import SIDES, sole_frames
from pipeline.control.lip_plan import com_for_zmp, project_into_polygon
from pipeline.control.point_mass_zmp import GRAVITY, zmp_cart_table
from pipeline.control.servo_compensation import StaticTorques, servo_offsets
from pipeline.control.support import convex_hull, sole_corners
from pipeline.errors import InputError
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

CONTACT_TOLERANCE = 0.002  # [m] a sole this close to the ground is on it (as in the kinematic replay)
SMOOTHING_S = 0.15  # [s] Savitzky–Golay window for the demonstration CoM's acceleration


@dataclass(frozen=True)
class BalancePlan:
    trajectory: RobotTrajectory
    """The re-planned trajectory (same frames and rate)."""
    com: Vec
    """(T, 3) [m] planned CoM (Pinocchio, of the re-planned frames)."""
    zmp: Vec
    """(T, 2) [m] reference ZMP: the demonstration's cart-table ZMP inside the shrunk support polygon."""
    contacts: NDArray[np.bool_]
    """(T, 2) left, right sole on the ground in the demonstration."""
    soles: Vec
    """(T, 2, 3) [m] left and right sole positions of the re-planned frames."""
    omega: float
    """[1/s] sqrt(g / h) of the mean CoM height."""
    servo_offsets: Vec
    """(T, n) [rad] target offsets τ / k_p that make the position servos hold each planned frame against
    gravity (:mod:`pipeline.control.servo_compensation`); zeros without servo gains."""
    stats: dict[str, Any]


def _kinematics(robot: Robot, traj: RobotTrajectory, margin: float = 0.0) -> tuple[Vec, Vec, Vec, Vec]:
    """CoM (T, 3), sole positions (T, 2, 3), sole corners (T, 2, 4, 3), and the corners of the soles shrunk
    by ``margin`` [m] on every side (T, 2, 4, 3), of every frame."""
    m, d = robot.model, robot.model.createData()
    frames = [robot.frame_id(sole_frames(robot)[side]) for side in SIDES]
    size = robot.description.feet.sole_size
    inner = (max(0.0, size[0] - 2 * margin), max(0.0, size[1] - 2 * margin))
    com = np.empty((traj.n_frames, 3))
    soles = np.empty((traj.n_frames, 2, 3))
    corners = np.empty((traj.n_frames, 2, 4, 3))
    shrunk = np.empty((traj.n_frames, 2, 4, 3))
    for t in range(traj.n_frames):
        q = robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t])
        com[t] = pin.centerOfMass(m, d, q)
        pin.updateFramePlacements(m, d)
        for s, f in enumerate(frames):
            soles[t, s] = d.oMf[f].translation
            corners[t, s] = sole_corners(d.oMf[f].translation, d.oMf[f].rotation, size)
            shrunk[t, s] = sole_corners(d.oMf[f].translation, d.oMf[f].rotation, inner)
    return com, soles, corners, shrunk


def _rebase(robot: Robot, traj: RobotTrajectory, joint_pos: Vec, contacts: NDArray[np.bool_]) -> tuple[Vec, Vec]:
    """Base poses (T, 3), (T, 4 wxyz) that put the first stance sole of each frame where ``traj`` has it."""
    m, d = robot.model, robot.model.createData()
    frames = [robot.frame_id(sole_frames(robot)[side]) for side in SIDES]
    base_pos = np.empty((traj.n_frames, 3))
    base_quat = np.empty((traj.n_frames, 4))
    for t in range(traj.n_frames):
        side = int(np.argmax(contacts[t])) if contacts[t].any() else 0
        pin.framesForwardKinematics(m, d, robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        world_sole = d.oMf[frames[side]].copy()
        pin.framesForwardKinematics(m, d, robot.q(np.zeros(3), [1.0, 0.0, 0.0, 0.0], joint_pos[t]))
        base = world_sole * d.oMf[frames[side]].inverse()
        x, y, z, w = pin.Quaternion(base.rotation).coeffs()
        base_pos[t], base_quat[t] = base.translation, [w, x, y, z]
    return base_pos, base_quat


def _swing_rotations(robot: Robot, traj: RobotTrajectory, contacts: NDArray[np.bool_]) -> list[list[Vec | None]]:
    """Per frame and sole, the swing sole's orientation turned evenly (slerp) from lift-off to touch-down,
    None in stance and in swings that start or end the clip (retargeted swing feet can spin about the
    vertical by tens of degrees, which twists the robot about its stance foot)."""
    m, d = robot.model, robot.model.createData()
    frames = [robot.frame_id(sole_frames(robot)[side]) for side in SIDES]
    rots = np.empty((traj.n_frames, 2, 3, 3))
    for t in range(traj.n_frames):
        pin.framesForwardKinematics(m, d, robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        for s, f in enumerate(frames):
            rots[t, s] = d.oMf[f].rotation
    out: list[list[Vec | None]] = [[None, None] for _ in range(traj.n_frames)]
    for s in (0, 1):
        t = 0
        while t < traj.n_frames:
            if contacts[t, s]:
                t += 1
                continue
            end = t
            while end < traj.n_frames and not contacts[end, s]:
                end += 1
            if t > 0 and end < traj.n_frames:
                lift, land = rots[t - 1, s], rots[end, s]
                turn = pin.log3(land @ lift.T)
                for k in range(t, end):
                    out[k][s] = pin.exp3(turn * (k - t + 1) / (end - t + 1)) @ lift
            t = end
    return out


def hold_ends(traj: RobotTrajectory, seconds: float) -> RobotTrajectory:
    """``traj`` with its first and last frame held for ``seconds`` each (the robot starts and ends at rest)."""
    n = round(seconds * traj.rate)
    if n == 0:
        return traj

    def pad(a: Vec) -> Vec:
        a = np.asarray(a)
        return np.concatenate([np.repeat(a[:1], n, axis=0), a, np.repeat(a[-1:], n, axis=0)])

    return dataclasses.replace(traj, base_pos=pad(traj.base_pos), base_quat=pad(traj.base_quat),
                               joint_pos=pad(traj.joint_pos), fit_error=None)


def plan_balance(robot: Robot, traj: RobotTrajectory, margin: float = 0.02, kp: Vec | None = None) -> BalancePlan:
    """The balance plan of ``traj`` (see the module docstring); ``margin`` [m] shrinks each sole; ``kp`` (n,)
    [N·m/rad], the servo stiffness, gives the compliance offsets."""
    dt = 1.0 / traj.rate
    window = max(5, round(SMOOTHING_S * traj.rate) | 1)
    if traj.n_frames <= window:
        raise InputError(f"balance = \"zmp\" needs a trajectory longer than {window} frames "
                         f"({window / traj.rate:.2f} s at {traj.rate:g} Hz) to estimate the CoM acceleration; got "
                         f"{traj.n_frames}; play it with balance = \"off\"", frames=traj.n_frames)
    sx, sy = robot.description.feet.sole_size
    if not 0 <= margin < min(sx, sy) / 2:
        raise InputError(f"[execute.zmp] margin = {margin} m must be >= 0 and below half the sole width "
                         f"({min(sx, sy) / 2:.3f} m for {robot.name})", margin=margin)
    com, _, corners, shrunk = _kinematics(robot, traj, margin)
    contacts = corners[..., 2].min(axis=2) < CONTACT_TOLERANCE
    acc = savgol_filter(com, window, 3, deriv=2, delta=dt, axis=0, mode="interp")
    acc[:, 2] = np.maximum(acc[:, 2], 0.5 - GRAVITY)  # the cart-table ZMP needs z̈ + g > 0
    demo_zmp = zmp_cart_table(com, acc)
    zmp = demo_zmp.copy()
    for t in range(traj.n_frames):
        pts = [shrunk[t, s] for s in (0, 1) if contacts[t, s]]
        if pts:
            zmp[t] = project_into_polygon(demo_zmp[t], convex_hull(np.concatenate(pts)[:, :2]))
    omega = float(np.sqrt(GRAVITY / float(np.mean(com[:, 2]))))
    planned = com_for_zmp(zmp, dt, omega, zmp[0], zmp[-1])  # at rest over the ZMP at both ends
    rotations = _swing_rotations(robot, traj, contacts)
    shifter = ComShifter(robot)
    joint_pos = np.array(traj.joint_pos)
    offset = np.zeros(robot.n)
    residual = 0.0
    for t in range(traj.n_frames):
        q = robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t])
        stance = (bool(contacts[t, 0]), bool(contacts[t, 1])) if contacts[t].any() else (True, True)
        start = robot.q(traj.base_pos[t], traj.base_quat[t],
                        np.clip(traj.joint_pos[t] + offset, robot.lower, robot.upper))
        result = shifter.shift_com(q, planned[t], stance=stance, start=start,
                                   sole_rotations=(rotations[t][0], rotations[t][1]))
        residual = max(residual, result.com_error)
        joint_pos[t] = robot.split_q(result.q)[2]
        offset = joint_pos[t] - traj.joint_pos[t]
    # the per-frame solutions jump where a knee reaches its limit: low-pass the joint offsets, then put the
    # stance sole back where the demonstration has it (the CoM and ZMP of the result are recomputed below)
    offsets = savgol_filter(joint_pos - traj.joint_pos, window, 2, axis=0, mode="interp")
    joint_pos = np.clip(np.asarray(traj.joint_pos) + offsets, robot.lower, robot.upper)
    base_pos, base_quat = _rebase(robot, traj, joint_pos, contacts)
    new = dataclasses.replace(traj, base_pos=base_pos, base_quat=base_quat, joint_pos=joint_pos,
                              report={**traj.report, "balance_plan": "zmp"})
    new_com, new_soles, _, _ = _kinematics(robot, new)
    offsets = np.zeros((traj.n_frames, robot.n))
    if kp is not None:
        torques = StaticTorques(robot)
        for t in range(traj.n_frames):
            stance = (bool(contacts[t, 0]), bool(contacts[t, 1])) if contacts[t].any() else (True, True)
            offsets[t] = servo_offsets(torques(robot.q(base_pos[t], base_quat[t], joint_pos[t]), stance), kp)
    shift = np.linalg.norm(planned - com[:, :2], axis=1)
    speed = np.abs(np.diff(joint_pos, axis=0)) * traj.rate
    stats = {
        "zmp_margin_m": margin,
        "omega_per_s": omega,
        "demo_zmp_moved_fraction": float(np.mean(np.linalg.norm(zmp - demo_zmp, axis=1) > 1e-9)),
        "com_shift_mean_m": float(shift.mean()),
        "com_shift_max_m": float(shift.max()),
        "com_shift_residual_max_m": float(np.max(np.linalg.norm(new_com[:, :2] - planned, axis=1))),
        "com_shift_solve_residual_max_m": residual,
        "com_height_change_max_m": float(np.max(np.abs(new_com[:, 2] - com[:, 2]))),
        "joint_change_max_rad": float(np.max(np.abs(joint_pos - traj.joint_pos))),
        "joint_velocity_peak_rad_s": float(speed.max()),
        "servo_offset_max_rad": float(np.abs(offsets).max()),
    }
    return BalancePlan(trajectory=new, com=new_com, zmp=zmp, contacts=contacts, soles=new_soles, omega=omega,
                       servo_offsets=offsets, stats=stats)
