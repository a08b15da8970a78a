"""Start pose: the first command must not step the robot away from where it stands.

:func:`check_start` compares the pose the robot measured (the WELCOME) with the trajectory's frame 0 and
refuses, in one line, when any joint differs by more than the tolerance. :func:`move_to_start` instead
prepends a minimum-jerk segment from the measured pose to frame 0,

    q(s) = q_m + (q_0 - q_m) (10 s^3 - 15 s^4 + 6 s^5),  s = t / T,

(the measured pose clipped to the joint limits: a servo under load can sag just past one), whose peak joint
speed ``1.875 |q_0 - q_m| / T`` is ``speed`` times the velocity limit (T at least
:data:`MIN_MOVE_S`), lengthened by half again while the inverse-dynamics torques of the segment exceed the
torque limit. The segment's base pose keeps frame 0's left sole where it is (its full placement), so a
measured pose whose legs differ from frame 0 (a servo's sag, a robot still settling) starts with the feet on
the ground instead of floating or sunk under frame 0's base. The caller preflights the whole result, so the
segment is checked (limits, torques, ZMP) and simulated from the measured pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.artifacts import RobotTrajectory
from pipeline.bridge.preflight import Limits, actuated_torques
from pipeline.errors import InputError
from pipeline.robot.model import Robot

MIN_MOVE_S = 0.5
"""[s] shortest move-to-start segment."""
MAX_STRETCH = 8
"""Times the segment is lengthened (x1.5 each) to bring its torques under the limit before giving up."""
MIN_JERK_PEAK_SPEED = 1.875
"""max over s of d/ds (10 s^3 - 15 s^4 + 6 s^5), reached at s = 1/2."""


@dataclass(frozen=True)
class MoveToStart:
    """The trajectory with the segment in front, and what the segment is."""

    trajectory: RobotTrajectory
    frames: int  # segment frames before the original frame 0
    duration_s: float
    max_offset_rad: float
    joint: str

    def as_dict(self) -> dict[str, float | int | str]:
        return {"frames": self.frames, "duration_s": self.duration_s, "max_offset_rad": self.max_offset_rad,
                "joint": self.joint}


def start_gap(measured: np.ndarray, traj: RobotTrajectory) -> float:
    """[rad] the largest difference over the joints between ``measured`` and frame 0 (inf if not finite)."""
    gap = np.abs(np.asarray(measured, dtype=float) - np.asarray(traj.joint_pos[0], dtype=float))
    return float(np.max(np.where(np.isfinite(gap), gap, np.inf)))


def check_start(measured: np.ndarray, traj: RobotTrajectory, tolerance: float, *, what: str = "frame 0") -> None:
    """Refuse when a joint of ``measured`` is further than ``tolerance`` [rad] from the trajectory's frame 0."""
    first = np.asarray(traj.joint_pos[0], dtype=float)
    gap = np.abs(np.asarray(measured, dtype=float) - first)
    joint = int(np.argmax(np.where(np.isfinite(gap), gap, np.inf)))
    if not gap[joint] <= tolerance:
        name = traj.joint_names[joint]
        raise InputError(
            f"start pose: joint {name} measures {measured[joint]:.4f} rad but {what} commands {first[joint]:.4f} "
            f"rad ({gap[joint]:.4f} rad apart, over start_tolerance {tolerance:.4f} rad); move the robot to the "
            "trajectory's first frame, or set move_to_start = true to prepend a move within the limits",
            joint=name, measured=float(measured[joint]), commanded=float(first[joint]), limit="start_pose",
            value=float(gap[joint]))


def min_jerk(q_from: np.ndarray, q_to: np.ndarray, n: int) -> np.ndarray:
    """(n, joints) minimum-jerk interpolation, both ends included, zero speed and acceleration at both."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return q_from + (q_to - q_from) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def move_to_start(measured: np.ndarray, traj: RobotTrajectory, robot: Robot, limits: Limits,
                  speed: float) -> MoveToStart:
    """``traj`` with a move from ``measured`` to its frame 0 in front (see the module docstring)."""
    measured = np.clip(np.asarray(measured, dtype=float), robot.lower, robot.upper)  # sag can pass a limit
    offset = np.abs(np.asarray(traj.joint_pos[0]) - measured)
    velocity = np.broadcast_to(np.asarray(limits.velocity, dtype=float), offset.shape)  # per joint
    joint = int(np.argmax(offset / velocity))
    duration = max(MIN_MOVE_S, MIN_JERK_PEAK_SPEED * float(offset[joint]) / (speed * float(velocity[joint])))
    for _ in range(MAX_STRETCH):
        moved = _prepend(measured, traj, duration, robot)
        segment = _head(moved.trajectory, moved.frames + 1)
        if np.all(np.abs(actuated_torques(segment, robot, limits.contact_height)) <= limits.effort):
            return moved
        duration *= 1.5
    return moved  # still over the torque limit: the caller's preflight refuses it, naming frame and joint


def _anchored_bases(robot: Robot, traj: RobotTrajectory, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base positions (k, 3) and quaternions wxyz (k, 4) that put the left sole of each row of ``joints`` (k, n)
    where frame 0 of ``traj`` has it."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    sole = robot.frame_id(robot.description.feet.left_sole_site)
    pin.framesForwardKinematics(model, data, robot.q(traj.base_pos[0], traj.base_quat[0], traj.joint_pos[0]))
    world = data.oMf[sole].copy()
    pos, quat = np.empty((len(joints), 3)), np.empty((len(joints), 4))
    for k, q_j in enumerate(joints):
        pin.framesForwardKinematics(model, data, robot.q(np.zeros(3), [1.0, 0.0, 0.0, 0.0], q_j))
        base = world * data.oMf[sole].inverse()  # the base frame of this row, sole at frame 0's placement
        x, y, z, w = pin.Quaternion(base.rotation).coeffs()
        pos[k], quat[k] = base.translation, (w, x, y, z)
    return pos, quat / np.linalg.norm(quat, axis=1, keepdims=True)


def _prepend(measured: np.ndarray, traj: RobotTrajectory, duration: float, robot: Robot) -> MoveToStart:
    n = math.ceil(duration * traj.rate) + 1
    seg = min_jerk(measured, np.asarray(traj.joint_pos[0], dtype=float), n)[:-1]
    k = len(seg)
    seg_pos, seg_quat = _anchored_bases(robot, traj, seg)
    base_pos = np.concatenate([seg_pos, traj.base_pos])
    base_quat = np.concatenate([seg_quat, traj.base_quat])
    joints = np.concatenate([seg, traj.joint_pos])
    offset = np.abs(np.asarray(traj.joint_pos[0]) - measured)
    out = RobotTrajectory(robot=traj.robot, joint_names=traj.joint_names, rate=traj.rate, base_pos=base_pos,
                          base_quat=base_quat, joint_pos=joints,
                          report={**dict(traj.report), "move_to_start_frames": k})
    return MoveToStart(out, k, (n - 1) / traj.rate, float(offset.max()),
                       traj.joint_names[int(np.argmax(offset))])


def _head(traj: RobotTrajectory, n: int) -> RobotTrajectory:
    return RobotTrajectory(robot=traj.robot, joint_names=traj.joint_names, rate=traj.rate,
                           base_pos=traj.base_pos[:n], base_quat=traj.base_quat[:n], joint_pos=traj.joint_pos[:n])
