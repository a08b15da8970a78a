"""balance = "footsteps": a dynamically consistent walk regenerated from a demonstration's footsteps.

1. Footsteps (:mod:`pipeline.planning.footsteps`) of the trajectory's soles, retimed and turned into foot
   trajectories (flat soles, or toe-off with ``toe_off`` > 0) and a reference ZMP
   (:mod:`pipeline.planning.footstep_gait`).
2. The CoM: Kajita's ZMP preview control of the cart-table model (:mod:`pipeline.control.preview`) at the
   stand pose's CoM height lowered by ``com_drop`` [m] (the stand pose's knees are almost straight; a
   constant CoM height over a step needs bent ones; by default ``COM_DROP_FRACTION`` of the stand pose's CoM
   height, so that it scales with the robot: 30 mm on HOAP-2, 75 mm on G1), held constant. ``step_scale``
   shortens the steps: each footstep's distance along the walking direction (the line from the first to the
   last footsteps' midpoint) from the first footsteps' midpoint is scaled, its offset across that line kept
   (a human step retargeted by the leg-length ratio is about 0.75 robot leg lengths, beyond a flat-footed
   robot's reach at a constant CoM height).
3. Whole body (:mod:`pipeline.control.walk_ik`): per frame the legs and base put both soles at their
   poses, the CoM at the plan and the pelvis upright with the mean yaw of the two soles; the waist and arms
   keep the demonstration's angles (linearly resampled to plan time, its first and last frame held), or with
   ``upper_body = "hold"`` the stand pose's (the demonstration's fast arm and waist motion makes G1's plan
   dynamically infeasible: its multibody ZMP leaves the support, models/g1/README.md; the executor's default
   ``"auto"`` chooses between them, and a scaled motion, from that ZMP: :mod:`pipeline.planning.footstep_auto`).
4. Servo compliance: each frame's target is offset by the joint torques that hold it over the servo
   stiffness (:mod:`pipeline.control.servo_compensation`): the inverse dynamics of the planned motion
   (finite-difference velocity and acceleration) balanced by the least-norm wrench on the stance soles.
5. Balance feedback: per frame the joint change per metre of horizontal CoM shift that keeps the soles, the
   CoM height and the base orientation (:meth:`pipeline.control.walk_ik.WalkIK.com_sensitivity`), which
   :mod:`pipeline.planning.com_feedback` uses to move the CoM from the measured state while the walk plays.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.artifacts import RobotTrajectory
from pipeline.axes import yaw_rotation
from pipeline.control.double_support import sole_frames
from pipeline.control.preview import PreviewController
from pipeline.control.servo_compensation import StaticTorques, servo_offsets
from pipeline.control.walk_ik import WalkIK
from pipeline.errors import InputError
from pipeline.planning.footstep_gait import Gait, build_gait, retime
from pipeline.planning.footsteps import Footstep, extract_footsteps
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


COM_DROP_FRACTION = 0.108
"""Default ``com_drop`` as a fraction of the stand pose's CoM height (HOAP-2: 29.8 mm of 276 mm, its former fixed
30 mm; G1: 74.5 mm of 690 mm, where its walk IK is exact on the BVH walk, while the fixed 30 mm left G1's knees at
their straight limit; the PiG walk's 25 cm wide steps still put G1's swing ankle roll at its limit)."""


@dataclass(frozen=True)
class FootstepPlan:
    trajectory: RobotTrajectory
    """(T frames at the demonstration's rate) the planned whole-body motion."""
    gait: Gait
    """Footsteps, foot trajectories, contacts and reference ZMP."""
    com: Vec
    """(T, 3) [m] planned CoM (preview control; z constant)."""
    com_zmp: Vec
    """(T, 2) [m] cart-table ZMP of the planned CoM (the preview controller's output)."""
    servo_offsets: Vec
    """(T, n) [rad] target offsets that make the servos hold the planned frames."""
    com_sensitivity: Vec
    """(T, n, 2) [rad/m] joint change per metre of horizontal CoM shift at each frame (module docstring, 5)."""
    stats: dict[str, Any]


def _pitch_rotation(pitch: Vec) -> Vec:
    c, s = np.cos(pitch), np.sin(pitch)
    rot = np.zeros((*np.shape(pitch), 3, 3))
    rot[..., 0, 0], rot[..., 0, 2], rot[..., 1, 1], rot[..., 2, 0], rot[..., 2, 2] = c, s, 1.0, -s, c
    return rot


def _resample(values: Vec, src_t: Vec, dst_t: Vec) -> Vec:
    return np.stack([np.interp(dst_t, src_t, values[:, j]) for j in range(values.shape[1])], axis=1)


def _approach(robot: Robot, ik: WalkIK, q: Vec, soles: list[pin.SE3], com: Vec, base_rot: Vec,
              stages: int = 10) -> Vec:
    """``q`` moved towards the targets along straight lines (SE(3) for the soles) from its own placements."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    now = [data.oMf[robot.frame_id(f)].copy() for f in sole_frames(robot).values()]
    com0 = np.array(pin.centerOfMass(robot.model, data, q))
    rot0 = np.array(data.oMf[robot.frame_id(robot.description.base_body)].rotation)
    for k in range(1, stages + 1):
        a = k / stages
        goals = [n * pin.exp6(a * pin.log6(n.inverse() * g)) for n, g in zip(now, soles, strict=True)]
        rot = rot0 @ pin.exp3(a * pin.log3(rot0.T @ base_rot))
        q = ik.solve(q, goals, (1 - a) * com0 + a * com, rot, iterations=20).q
    return q


def _walking_direction(steps: list[Footstep]) -> tuple[Vec, Vec]:
    """The first footsteps' midpoint (2,) and the unit walking direction (2,): towards the last footsteps' midpoint
    (x when they coincide)."""
    def mid(group: list[Footstep]) -> Vec:
        return np.mean([[f.x, f.y] for f in group], axis=0)

    first = mid([next(f for f in steps if f.side == s) for s in (0, 1)])
    last = mid([next(f for f in reversed(steps) if f.side == s) for s in (0, 1)])
    d = last - first
    return first, d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])


def turn_steps(steps: list[Footstep], toe_out: float) -> list[Footstep]:
    """``steps`` with each sole's yaw from the walking direction (its toe-out, wrapped to ±π) scaled by ``toe_out``
    (1: as they are; 0: every sole along the walking direction)."""
    if toe_out == 1.0:
        return steps
    _, d = _walking_direction(steps)
    heading = float(np.arctan2(d[1], d[0]))
    out = []
    for f in steps:
        off = float(np.angle(np.exp(1j * (f.yaw - heading))))  # the toe-out, wrapped
        out.append(dataclasses.replace(f, yaw=f.yaw - (1 - toe_out) * off))
    return out


def scale_steps(steps: list[Footstep], scale: float) -> list[Footstep]:
    """``steps`` with their distances along the walking direction scaled by ``scale`` (module docstring)."""
    first, d = _walking_direction(steps)
    out = []
    for f in steps:
        rel = np.array([f.x, f.y]) - first
        along = float(rel @ d)
        p = first + rel - (1 - scale) * along * d
        out.append(dataclasses.replace(f, x=float(p[0]), y=float(p[1])))
    return out


def plan_footsteps(robot: Robot, traj: RobotTrajectory, kp: Vec | None = None, *, time_scale: float = 1.0,
                   lead_in: float = 0.5, clearance: float = 0.025, com_drop: float | None = None,
                   min_double_support: float = 0.1, dynamic_offsets: bool = True,
                   step_scale: float = 0.5, toe_off: float = 0.0, upper_body: str = "demo",
                   toe_out: float = 1.0) -> FootstepPlan:
    """The footstep plan of ``traj`` (see the module docstring); ``kp`` (n,) [N·m/rad] gives the offsets;
    ``com_drop`` None: ``COM_DROP_FRACTION`` of the stand pose's CoM height; ``upper_body`` "demo" or "hold";
    ``toe_out`` the share of the demonstration's toe-out kept (:func:`turn_steps`)."""
    if upper_body not in ("demo", "hold"):
        raise InputError(f"[execute.footsteps] upper_body = {upper_body!r} must be \"demo\" or \"hold\"",
                         upper_body=upper_body)
    if not 0 <= clearance < 0.1:
        raise InputError(f"[execute.footsteps] clearance = {clearance} m must be in [0, 0.1)", clearance=clearance)
    stand = robot.pose_q("stand")
    if com_drop is None:
        com_drop = COM_DROP_FRACTION * float(robot.com(stand)[2])
    height = float(robot.com(stand)[2]) - com_drop
    if not 0.5 * float(robot.com(stand)[2]) < height <= float(robot.com(stand)[2]):
        raise InputError(f"[execute.footsteps] com_drop = {com_drop} m must be in [0, {robot.com(stand)[2] / 2:.3f}) m "
                         "(half the stand pose's CoM height)", com_drop=com_drop)
    duration = (traj.n_frames - 1) / traj.rate
    if not 0 < step_scale <= 1:
        raise InputError(f"[execute.footsteps] step_scale = {step_scale} must be in (0, 1]", step_scale=step_scale)
    if not 0 <= toe_out <= 1:
        raise InputError(f"[execute.footsteps] toe_out = {toe_out} must be in [0, 1]", toe_out=toe_out)
    steps = retime(turn_steps(scale_steps(extract_footsteps(robot, traj), step_scale), toe_out), time_scale, lead_in,
                   duration, min_double_support)
    gait = build_gait(steps, traj.rate, clearance, lead_in / 2, toe_off, robot.description.feet.sole_size[0] / 2)
    dt = 1.0 / traj.rate
    preview = PreviewController(dt, height).track(gait.zmp)
    n_t = len(gait.time)
    com = np.concatenate([preview.com, np.full((n_t, 1), height)], axis=1)
    demo_t = np.asarray(lead_in + time_scale * np.arange(traj.n_frames) / traj.rate, dtype=float)
    joints = _resample(np.asarray(traj.joint_pos), demo_t, gait.time)
    legs = np.array([robot.joint_names.index(j) for j in robot.joint_group("legs")])
    if upper_body == "hold":
        others = np.setdiff1d(np.arange(robot.n), legs)
        joints[:, others] = robot.split_q(stand)[2][others]
    ik = WalkIK(robot)
    rot = yaw_rotation(gait.sole_yaw) @ _pitch_rotation(gait.sole_pitch)
    base_rot = yaw_rotation(gait.sole_yaw.mean(axis=1))
    x = robot.q(np.r_[gait.sole_pos[0, :, :2].mean(axis=0), stand[2]], [1.0, 0.0, 0.0, 0.0], robot.split_q(stand)[2])
    base_pos, base_quat, joint_pos = np.empty((n_t, 3)), np.empty((n_t, 4)), np.empty((n_t, robot.n))
    sole_err = com_err = 0.0
    at_limit = 0
    qs = np.empty((n_t, robot.nq))
    for t in range(n_t):
        start = x.copy()
        start[7:] = joints[t]
        start[7 + legs] = x[7 + legs]
        soles = [pin.SE3(rot[t, s], gait.sole_pos[t, s]) for s in (0, 1)]
        if t == 0:  # far from the stand pose: reach the first frame's targets in stages
            start = _approach(robot, ik, start, soles, com[t], base_rot[t])
        res = ik.solve(start, soles, com[t], base_rot[t], iterations=60 if t == 0 else 20)
        x = res.q
        sole_err, com_err = max(sole_err, res.sole_error), max(com_err, res.com_error)
        j = x[7:]
        at_limit += int(np.any((j[legs] <= robot.lower[legs] + 1e-9) | (j[legs] >= robot.upper[legs] - 1e-9)))
        qs[t] = x
        base_pos[t], base_quat[t], joint_pos[t] = robot.split_q(x)
    offsets = np.zeros((n_t, robot.n))
    if kp is not None:
        torques = StaticTorques(robot)
        v = np.array([pin.difference(robot.model, qs[max(t - 1, 0)], qs[min(t + 1, n_t - 1)]) for t in range(n_t)])
        v /= 2 * dt
        a = np.gradient(v, dt, axis=0)
        for t in range(n_t):
            stance = (bool(gait.contacts[t, 0]), bool(gait.contacts[t, 1]))
            offsets[t] = servo_offsets(torques(qs[t], stance, v[t], a[t]) if dynamic_offsets
                                       else torques(qs[t], stance), kp)
    sensitivity = np.array([ik.com_sensitivity(q) for q in qs])
    planned = RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=traj.rate, base_pos=base_pos,
                              base_quat=base_quat, joint_pos=np.clip(joint_pos, robot.lower, robot.upper),
                              report={**traj.report, "balance_plan": "footsteps"})
    touchdowns = [f for f in steps if f.start > 0]
    speed = np.abs(np.diff(joint_pos, axis=0)) * traj.rate
    stats = {
        "com_height_m": height,
        "com_drop_m": com_drop,
        "footsteps": len(steps),
        "steps": len(touchdowns),
        "step_sides": [f.side for f in touchdowns],
        "clearance_m": clearance,
        "min_double_support_s": min_double_support,
        "upper_body": upper_body,
        "toe_out": toe_out,
        "preview_zmp_error_max_m": float(np.max(np.linalg.norm(preview.zmp - gait.zmp, axis=1))),
        "preview_zmp_error_rms_m": float(np.sqrt(np.mean(np.sum((preview.zmp - gait.zmp) ** 2, axis=1)))),
        "ik_sole_error_max": sole_err,
        "ik_com_error_max_m": com_err,
        "ik_frames_at_leg_limit": at_limit,
        "joint_velocity_peak_rad_s": float(speed.max()),
        "servo_offset_max_rad": float(np.abs(offsets).max()),
    }
    return FootstepPlan(trajectory=planned, gait=gait, com=com, com_zmp=preview.zmp, servo_offsets=offsets,
                        com_sensitivity=sensitivity, stats=stats)


def load_share(gait: Gait) -> Vec:
    """(T,) the right sole's share ``w`` of the load: 0 or 1 in single support, in double support the reference
    ZMP's position along the segment from the left to the right sole, clipped to [0, 1] (so it moves smoothly
    from one sole to the other)."""
    left, right = gait.sole_pos[:, 0, :2], gait.sole_pos[:, 1, :2]
    span = right - left
    along = np.einsum("ij,ij->i", gait.zmp - left, span) / np.maximum(np.einsum("ij,ij->i", span, span), 1e-12)
    share = np.clip(along, 0.0, 1.0)
    return np.where(gait.contacts[:, 0], np.where(gait.contacts[:, 1], share, 0.0), 1.0)

