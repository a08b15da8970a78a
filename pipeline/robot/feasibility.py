"""What a robot can follow: the one definition of joint-velocity and joint-torque feasibility.

The retargeter plans to it and the hardware preflight checks it, so a trajectory the retargeter calls
feasible is one the preflight accepts.

Limits are per joint: a number for every joint or an (n,) array, normally :func:`robot_limits` (the robot's
``velocity_limits`` / ``effort_limits``, robot.toml ``[limits]`` with its per-joint tables), the one source the
retargeter's report and the hardware preflight read.

- **Velocity.** Forward differences of consecutive joint targets, ``|q[t+1] − q[t]| · rate``, must be at most
  each joint's velocity limit. The retargeter plans to ``(1 − VELOCITY_MARGIN)`` of it (:func:`planning_velocity`)
  so that rounding, resampling and a re-check at the limit never refuse its output.
- **Torque.** ``pin.rnea(q, v, a)`` with the floating base, ``v`` and ``a`` by finite differences
  (``pin.difference`` of consecutive configurations, central velocities). The 6 base rows are the wrench the
  ground must supply; it is split over the soles within ``contact_height`` of z = 0 by the least-squares
  (minimum-norm) contact wrench ``f`` solving ``J_c,baseᵀ f = τ_base``; the actuated torques are
  ``τ_j − J_c,jᵀ f``. With no sole on the ground the base wrench is ignored (the base is assumed held).

Retiming: played ``s`` times slower, velocities scale by 1/s and the torques by ``τ_g + (τ − τ_g)/s²``
(``τ_g`` the static torques, v = a = 0), exactly, since inverse dynamics is linear in ``a`` and quadratic
in ``v`` and the contacts do not change; :func:`time_scale_needed` solves that for the smallest ``s``. A pose whose
static torque alone is over a limit needs ``s = inf``: the retargeter keeps every pose's static torques
(:func:`static_torques`) within :func:`planning_torque`, ``(1 − TORQUE_MARGIN)`` of the limit
(``plugins/riley/torque.py``; riley's ``torque_margin`` gives another margin).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError
from pipeline.robot.model import Robot

Array = NDArray[np.float64]
Limit = float | ArrayLike
"""A limit for every joint (a number) or per joint (an (n,) array)."""
VELOCITY_MARGIN = 0.02
"""Fraction of the velocity limit the retargeter keeps free: it plans to 98 % of the limit."""
TORQUE_MARGIN = 0.1
"""Fraction of the torque limit the retargeter keeps free of *static* torque (:func:`planning_torque`): a pose it
outputs holds still with at most 90 % of each joint's limit, so retiming can always bring the dynamic rest under it
(a static overload no time scale cures) and a re-check at the limit never refuses it."""
CONTACT_HEIGHT = 0.005
"""[m] a sole this close to the ground carries load (the preflight's default)."""


@dataclass(frozen=True)
class Violation:
    """The worst frame of a failed check: ``frame`` (to ``frame + 1`` for velocities), joint, value, limit."""

    check: str
    frame: int
    joint: str
    value: float
    limit: float

    def message(self) -> str:
        if self.check == "velocity":
            return (f"trajectory frame {self.frame}: joint {self.joint} moves at {self.value:.3f} rad/s to frame "
                    f"{self.frame + 1}, over the velocity limit {self.limit:.3f} rad/s; slow it down (retime it, "
                    "e.g. retarget with time_scale) or lower its amplitude")
        return (f"trajectory frame {self.frame}: joint {self.joint} needs {self.value:.3f} N·m (inverse dynamics), "
                f"over the torque limit {self.limit:.3f} N·m; slow the motion down (time_scale) or reduce its "
                "accelerations")


def robot_limits(robot: Robot, velocity: float = 0.0, effort: float = 0.0) -> tuple[Array, Array]:
    """(n,) [rad/s] and (n,) [N m] the per-joint velocity and torque limits of ``robot`` (robot.toml ``[limits]``),
    each capped at ``velocity`` / ``effort`` where that is not 0 (a configured tighter limit)."""
    v, e = robot.velocity_limits.copy(), robot.effort_limits.copy()
    return (np.minimum(v, velocity) if velocity else v), (np.minimum(e, effort) if effort else e)


def _per_joint(limit: Limit, n: int) -> Array:
    return np.broadcast_to(np.asarray(limit, dtype=float), (n,))


def _worst_over(mag: Array, limit: Limit, check: str, names: tuple[str, ...]) -> Violation | None:
    """The entry of ``mag`` (T, n) furthest over its joint's limit (by ratio), or None when all are within."""
    if not mag.size:
        return None
    lim = _per_joint(limit, mag.shape[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(mag > lim, mag / lim, 0.0)
    if not np.any(mag > lim):
        return None
    frame, joint = (int(i) for i in np.unravel_index(int(np.argmax(ratio)), ratio.shape))
    return Violation(check, frame, names[joint], float(mag[frame, joint]), float(lim[joint]))


def planning_velocity(limit: float) -> float:
    """[rad/s] the velocity bound a planner uses for a robot whose limit is ``limit``."""
    return limit * (1.0 - VELOCITY_MARGIN)


def planning_torque(limit: Limit, margin: float = TORQUE_MARGIN) -> Array:
    """[N m] the static torque a planner allows a joint whose torque limit is ``limit`` (a number or (n,)), keeping
    ``margin`` of it free (default :data:`TORQUE_MARGIN`)."""
    return np.asarray(np.asarray(limit, dtype=float) * (1.0 - margin))


def joint_velocities(joint_pos: Array, rate: float) -> Array:
    """(T−1, n) [rad/s] forward-difference joint velocities."""
    return np.asarray(np.diff(np.asarray(joint_pos, float), axis=0) * rate)


def configurations(robot: Robot, base_pos: Array, base_quat_wxyz: Array, joint_pos: Array) -> Array:
    """(T, nq) Pinocchio configurations of a trajectory."""
    return np.array([robot.q(base_pos[k], base_quat_wxyz[k], joint_pos[k]) for k in range(len(joint_pos))])


def torques(robot: Robot, qs: Array, rate: float, contact_height: float = CONTACT_HEIGHT) -> tuple[Array, Array]:
    """(T, n) [N m] actuated torques of configurations ``qs`` (T, nq) played at ``rate``, and (T, n) the static
    torques that hold each configuration still (v = a = 0, same contacts)."""
    model, data = robot.model, robot.model.createData()
    n = len(qs)
    if n < 2:
        return np.zeros((n, robot.n)), np.zeros((n, robot.n))
    d = np.array([pin.difference(model, qs[k], qs[k + 1]) for k in range(n - 1)]) * rate
    v = np.concatenate([d[:1], (d[:-1] + d[1:]) / 2, d[-1:]])
    acc = np.concatenate([np.zeros((1, robot.nv)), np.diff(d, axis=0) * rate, np.zeros((1, robot.nv))])
    soles = _sole_frames(robot)  # looked up once, not per frame
    forces = np.empty((n, robot.nv, 2))
    jacs = np.zeros((n, 6 * len(soles), robot.nv))  # each frame's soles on the ground, stacked as contact_torques's
    on = np.zeros((n, len(soles)), dtype=bool)
    sole_pos = [data.oMf[f].translation for f in soles]  # live views of data's placements, fetched once
    for k, q in enumerate(qs):
        forces[k, :, 0] = pin.rnea(model, data, q, v[k], acc[k])
        forces[k, :, 1] = pin.computeGeneralizedGravity(model, data, q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        row = 0
        for s, f in enumerate(soles):
            if sole_pos[s][2] < contact_height:
                on[k, s] = True
                jacs[k, row:row + 6] = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
                row += 6
    held = _held_by_contacts(forces, jacs, on)
    return held[:, 6:, 0], held[:, 6:, 1]


def _held_by_contacts(forces: Array, jacs: Array, on: NDArray[np.bool_]) -> Array:
    """(T, nv, k) ``forces`` (T, nv, k) less ``J_cᵀ f`` of each frame's least-norm contact wrench, the frames grouped
    by how many soles are on the ground (``on``, (T, S)) and each group's products and solves batched: per frame the
    operations of :func:`contact_torques` (numpy's batched products and solves run the 2-D ones on each frame)."""
    held = np.array(forces, dtype=float)
    count = on.sum(axis=1)
    for c in np.unique(count[count > 0]).tolist():
        idx = np.flatnonzero(count == c)
        jc = jacs[idx, : 6 * c]  # (B, 6c, nv)
        base = jc[:, :, :6]
        f = base @ np.linalg.solve(np.swapaxes(base, 1, 2) @ base, held[idx, :6])
        jt = np.swapaxes(jc, 1, 2)
        for i in range(held.shape[2]):
            held[idx, :, i] = held[idx, :, i] - (jt @ f[:, :, i, None])[:, :, 0]
    return held


def contact_torques(robot: Robot, data: pin.Data, q: Array, forces: Array, stance: Sequence[bool] | None = None,
                    contact_height: float = CONTACT_HEIGHT, soles: Sequence[int] | None = None) -> Array:
    """(n, k) [N m] actuated joint torques ``τ_j − J_c,jᵀ f`` of generalised forces ``forces`` (nv, k) at ``q``
    (nq,), the least-norm contact wrench ``f`` (``J_c,baseᵀ f = τ_base``) taken by the soles on the ground: those
    of ``stance`` (left, right), or with None those within ``contact_height`` [m] of z = 0. With no sole on the
    ground the base rows are dropped (the base is held). The one definition of how joint torques meet the contacts:
    the servo compensation (:class:`pipeline.control.servo_compensation.StaticTorques`) calls it, and the preflight's
    inverse dynamics (:func:`torques`) runs its operations on every frame at once. ``soles``: the (left, right) sole
    frame ids when the caller has them (looked up otherwise). Updates ``data``'s joint Jacobians and frame
    placements at ``q``."""
    model = robot.model
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    soles = _sole_frames(robot) if soles is None else soles
    oMf = data.oMf
    on = [oMf[f].translation[2] < contact_height for f in soles] if stance is None else list(stance)
    jacs = [np.array(pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED))
            for f, down in zip(soles, on, strict=True) if down]
    held = np.array(forces, dtype=float)
    if jacs:
        jc = np.concatenate(jacs)
        base = jc[:, :6]  # minimum-norm f with base.T f = tau_base: f = base (base.T base)^-1 tau_base
        f = base @ np.linalg.solve(base.T @ base, held[:6])
        for i in range(held.shape[1]):
            held[:, i] = held[:, i] - jc.T @ f[:, i]
    return held[6:]


def _sole_frames(robot: Robot) -> list[int]:
    return [robot.frame_id(robot.description.feet.left_sole_site),
            robot.frame_id(robot.description.feet.right_sole_site)]


def soles_on_ground(robot: Robot, data: pin.Data, q: Array, contact_height: float = CONTACT_HEIGHT) -> list[bool]:
    """(left, right): is each sole within ``contact_height`` [m] of z = 0 at ``q``, the soles that carry load in
    :func:`contact_torques`. Updates ``data``'s frame placements at ``q``."""
    pin.framesForwardKinematics(robot.model, data, q)
    return [bool(data.oMf[f].translation[2] < contact_height) for f in _sole_frames(robot)]


def static_torques(robot: Robot, data: pin.Data, q: Array, stance: Sequence[bool] | None = None,
                   contact_height: float = CONTACT_HEIGHT) -> Array:
    """(n,) [N m] the actuated torques that hold ``q`` still (v = a = 0) on the soles of ``stance`` (None: those on
    the ground): :func:`contact_torques` of gravity, the static part :func:`torques` returns and that no time
    scale changes."""
    grav = np.array(pin.computeGeneralizedGravity(robot.model, data, q))
    return np.asarray(contact_torques(robot, data, q, grav[:, None], stance, contact_height)[:, 0])


def actuated_torques(robot: Robot, qs: Array, rate: float, contact_height: float = CONTACT_HEIGHT) -> Array:
    """(T, n) [N m] actuated joint torques of configurations ``qs`` (T, nq) played at ``rate``."""
    return torques(robot, qs, rate, contact_height)[0]


def check_velocity(joint_pos: Array, rate: float, limit: Limit, names: tuple[str, ...]) -> Violation | None:
    """The velocity furthest over its joint's ``limit`` (relative to it), or None when every joint is within."""
    return _worst_over(np.abs(joint_velocities(joint_pos, rate)), limit, "velocity", names)


def check_torque(tau: Array, limit: Limit, names: tuple[str, ...]) -> Violation | None:
    """The torque in ``tau`` (T, n) furthest over its joint's ``limit`` (relative to it), or None."""
    return _worst_over(np.abs(np.asarray(tau, dtype=float)), limit, "torque", names)


def check(robot: Robot, qs: Array, rate: float, velocity_limit: Limit, effort_limit: Limit,
          contact_height: float = CONTACT_HEIGHT) -> Violation | None:
    """The first failed check (velocity, then torque) of configurations ``qs`` at ``rate``, or None."""
    names = robot.joint_names
    bad = check_velocity(qs[:, 7:], rate, velocity_limit, names)
    if bad is not None:
        return bad
    return check_torque(actuated_torques(robot, qs, rate, contact_height), effort_limit, names)


def require(robot: Robot, qs: Array, rate: float, velocity_limit: Limit, effort_limit: Limit,
            contact_height: float = CONTACT_HEIGHT) -> None:
    """:func:`check`, raising InputError (frame, joint, limit and value as evidence) on a violation."""
    bad = check(robot, qs, rate, velocity_limit, effort_limit, contact_height)
    if bad is not None:
        raise InputError(bad.message(), frame=bad.frame, joint=bad.joint, limit=bad.check, value=bad.value)


def time_scale_needed(robot: Robot, qs: Array, rate: float, velocity_limit: Limit, effort_limit: Limit,
                      contact_height: float = CONTACT_HEIGHT) -> dict[str, float]:
    """Smallest slow-down ``s`` for the velocity and for the torque checks (``inf``: no retiming helps; below 1:
    the trajectory could even be played faster).

    Returns ``{"velocity": s_v, "torque": s_t, "time_scale": max(s_v, s_t)}``.
    """
    return _needed(qs, rate, velocity_limit, effort_limit, *torques(robot, qs, rate, contact_height))


def assess(robot: Robot, qs: Array, rate: float, velocity_limit: Limit, effort_limit: Limit,
           contact_height: float = CONTACT_HEIGHT) -> tuple[Violation | None, dict[str, float]]:
    """:func:`check` and :func:`time_scale_needed` in one pass over the inverse dynamics."""
    tau, tau_g = torques(robot, qs, rate, contact_height)
    bad = check_velocity(qs[:, 7:], rate, velocity_limit, robot.joint_names) or \
        check_torque(tau, effort_limit, robot.joint_names)
    return bad, _needed(qs, rate, velocity_limit, effort_limit, tau, tau_g)


def _needed(qs: Array, rate: float, velocity_limit: Limit, effort_limit: Limit, tau: Array, tau_g: Array
            ) -> dict[str, float]:
    vel = np.abs(joint_velocities(qs[:, 7:], rate))
    s_v = float((vel / _per_joint(velocity_limit, vel.shape[1])).max()) if vel.size else 0.0
    effort_limit = _per_joint(effort_limit, tau.shape[1])
    dyn = tau - tau_g
    # |tau_g + dyn x| <= E with x = 1/s² in (0, 1]: the largest admissible x per entry
    with np.errstate(divide="ignore", invalid="ignore"):
        x_hi = np.where(dyn > 0, (effort_limit - tau_g) / dyn, np.where(dyn < 0, (-effort_limit - tau_g) / dyn, 1.0))
    x_hi = np.where(np.abs(tau_g) > effort_limit, 0.0, x_hi)
    x = float(x_hi.min()) if x_hi.size else math.inf
    s_t = 1.0 / math.sqrt(x) if x > 0 else math.inf
    return {"velocity": s_v, "torque": s_t, "time_scale": max(s_v, s_t)}
