"""Kinematic whole-body controller of the punch: CoM on a line with both feet fixed, the punch in its null space.

Per control step (``dt``) on a kinematic model ``q`` (Pinocchio), with the right sole as the support that
eliminates the floating base (:func:`pipeline.control.double_support.com_jacobian_double_support`):

* CoM task (eq. 4.13–4.15): ``q̇₁ = J_ds,W⁺ ċ``, ``ċ = u·a + K_c (c_ref − c)``, with the policy's speed ``a``
  along the unit line ``u = (sin φ, cos φ, 0)`` (φ from the y axis towards the x axis, ch. 4.5.1) and
  ``c_ref`` the integral of ``u·a`` (z held). ``J_ds`` already keeps the other sole fixed.
* Punch (eq. 4.24): the right hand relative to the pelvis (pelvis frame, the dissertation's "base link")
  tracks ``[r_ref(t), y₀, z₀]``; ``k = (J_ra P)_V⁺ (ṙ_ra − J_ra q̇₁)``, ``q̇ = q̇₁ + P k`` with
  ``P = N (I − J_ds⁺ J_ds)`` the projector that leaves the soles and the CoM unchanged to first order.
* ``q ← q ⊕ v dt`` with the base velocity of the fixed support sole; joints are clipped to their limits.

Cost per step (issue #24): one Pinocchio pass (:class:`~plugins.punch.kinematics.PunchKinematics`, frame ids
cached) and, in the weighted mode, everything after it in one compiled call
(:func:`~plugins.punch.compiled_rates.weighted_rates`: the damped pseudo-inverses by Cholesky of their 3 × 3 / 6 × 6
normal equations, no n × n matrix formed, the projectors N and P applied as ``x − C⁺ (C x)``). Where that call
declines (a singular or ill-conditioned system) :meth:`PunchController.lapack_rates` does the same with NumPy and
LAPACK (:func:`damped_right_inverse`, the SVD where the normal equations are ill-conditioned); the two agree to
rounding. The settings are checked once, in the constructor, not per step.

Feature-space mode (ch. 5.5, ``space`` given, :class:`SpaceBasis`): the CoM redundancy is resolved in the
demonstration's feature space instead of by the weighted pseudo-inverse. The right arm stays *outside* the
space (its rows of W are zeroed and W re-orthonormalised), because the punch needs it and a karate clip's arm
synergies are not the ones of this punch. Velocities are written in ``z = [ẏ (M), q̇_arm (4)]`` with
``q̇ = B z``, ``B = [W | E_arm]``:

* J for the CoM is the world CoM Jacobian with the right sole fixed (``J_C,s``, :class:`DoubleSupportJacobian`
  ``.com``), and the left-sole constraint ``C`` is imposed *inside* the space: ``N_f = I − (C W)⁺ (C W)``,
  ``J_f = J_C,s W N_f`` (3, M). Using ``J_ds W`` with ``J_ds = J_C,s N`` (N the joint-space sole projector)
  would not do: ``W ẏ`` is not in the null space of C, so the soles would slide, and ``N W ẏ`` leaves span(W).
* ``ẏ₁ = J_f⁺ ċ + N_f (I − J_f⁺ J_f) ξ``, ``ξ = g Wᵀ (q̄ − q)`` (a pull towards the demonstration's mean
  posture q̄ in the null space of the CoM and the soles; g = ``space_posture_gain``, 0 by default).
* The punch as before, in z: ``P = N_z (I − J_z⁺ J_z)`` with ``N_z`` the sole projector and ``J_z = J_C,s B N_z``;
  it moves the arm freely and the body only inside span(W), so the non-arm joints move only in span(W).

Weights (eq. 4.14's W is a *cost*, :func:`pipeline.control.pseudo_inverse.weighted_pinv`): each printed weight
of ch. 4.5.1 is read so that its stated aim holds. CoM controller: "right arm 0.01 so that the arm is not
used" — 0.01 is how much a joint is *used*, so its cost is 1/0.01 = 100. Arm controller: "body joints 3.0 so
that the punch mainly uses the arm" — 3.0 is a cost. Both are configurable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg import lapack

from pipeline.artifacts import FeatureSpace
from pipeline.control.double_support import double_support_from_jacobians
from pipeline.control.pseudo_inverse import GRAM_MAX_COND, gram_pinv
from pipeline.errors import InputError
from pipeline.robot.model import Robot
from plugins.punch.compiled_rates import weighted_rates
from plugins.punch.kinematics import PunchKinematics
from plugins.punch.options import ControlConfig, PunchMotionConfig
from plugins.punch.punch_arm import punch_arm

Vec = NDArray[np.float64]


_DGESV: Any = lapack.dgesv
_DPOSV: Any = lapack.dposv
_DPOTRI: Any = lapack.dpotri
_RIDGES: dict[tuple[int, float], Vec] = {}
"""λ² I of each (size, damping) used so far."""


def damped_right_inverse(jacobian: Vec, inv_weights: Vec | None, damping: float) -> Vec:
    """``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹`` (n, m) of J (m, n): :func:`~pipeline.control.pseudo_inverse.gram_pinv` by one
    Cholesky solve of the m × m normal equations (LAPACK ``dposv``) instead of an LU inverse.

    ``inv_weights``: reciprocals (n,) of the diagonal weights, or None. Where those equations are not positive
    definite, or ``tr(G) tr(G⁻¹)`` exceeds :data:`~pipeline.control.pseudo_inverse.GRAM_MAX_COND` (gram_pinv's test),
    it returns :func:`gram_pinv`, whose SVD path then gives the weighted pseudo-inverse. Nothing is checked."""
    jw = jacobian if inv_weights is None else jacobian * inv_weights
    gram = jw @ jacobian.T
    if damping > 0:
        key = (gram.shape[0], damping)
        ridge = _RIDGES.get(key)
        if ridge is None:
            ridge = _RIDGES[key] = damping * damping * np.eye(gram.shape[0])
        gram += ridge
    chol, solved, info = _DPOSV(gram, jw)  # (m, n): G⁻¹ J W⁻¹
    if info == 0:
        inv, info = _DPOTRI(chol)  # upper triangle of G⁻¹ (its diagonal is all the bound needs)
        step = gram.shape[0] + 1  # the diagonal's stride in either memory order (traces as lists: ~5x cheaper)
        bound = sum(gram.ravel("K")[::step].tolist()) * sum(inv.ravel("K")[::step].tolist())
        if info == 0 and 0.0 < bound <= GRAM_MAX_COND:
            return np.asarray(solved.T)
    return gram_pinv(jacobian, inv_weights, damping)

def com_line(phi: float) -> Vec:
    """Unit direction (3,) of the CoM line: ``(sin φ, cos φ, 0)`` (eq. of ch. 4.5.1)."""
    return np.array([np.sin(phi), np.cos(phi), 0.0])


def hand_relative(robot: Robot, q: Vec) -> tuple[Vec, Vec]:
    """The punching hand (robot.toml [tasks.punch] hand) from the pelvis in the pelvis frame (3,), and its Jacobian
    (3, n) on the joints."""
    hand = punch_arm(robot).hand_frame
    pelvis_p, pelvis_r = robot.frame_placement(robot.description.base_body, q)
    hand_p, _ = robot.frame_placement(hand, q)
    jac = robot.frame_jacobian(hand, q)[:3, 6:]
    return pelvis_r.T @ (hand_p - pelvis_p), pelvis_r.T @ jac


def ready_pose(robot: Robot, punch: PunchMotionConfig, pose: str = "stand", iterations: int = 50) -> Vec:
    """The start configuration: ``pose`` with the right fist at ``(q, shoulder y, shoulder z − hand_drop)``
    from the pelvis, by damped least squares on the right-arm joints.

    The arm, its hand and shoulder, the IK's start angles and the scale of ``q`` and ``hand_drop`` for this robot's
    arm come from robot.toml [tasks.punch] (:func:`~plugins.punch.punch_arm.punch_arm`)."""
    arm = punch_arm(robot)
    q = robot.pose_q(pose)
    idx = list(arm.indices)
    q[7 + np.array(idx)] = [arm.ready.get(n, 0.0) for n in arm.joints]
    shoulder_p, _ = robot.frame_placement(arm.shoulder_frame, q)
    pelvis_p, pelvis_r = robot.frame_placement(robot.description.base_body, q)
    s = pelvis_r.T @ (shoulder_p - pelvis_p)
    target = np.array([arm.length_scale * punch.bias, s[1], s[2] - arm.length_scale * punch.hand_drop])
    for _ in range(iterations):
        r, jac = hand_relative(robot, q)
        j = jac[:, idx]
        step = j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(3), target - r)
        q[7 + np.array(idx)] = np.clip(q[7 + np.array(idx)] + step, robot.lower[idx], robot.upper[idx])
    return q


@dataclass(frozen=True)
class SpaceBasis:
    """A feature space in the robot's joint order, restricted to the joints the CoM controller may use."""

    basis: Vec
    """(n, M) orthonormal columns; zero rows on the right arm (and on joints the space does not cover)."""
    mean: Vec
    """(n,) [rad] the demonstration's mean posture (the space's offset; 0 where the space has no row)."""

    def residual(self, displacement: Vec) -> float:
        """‖d − W Wᵀ d‖ of a joint displacement (n,) or of each row of (T, n), the largest."""
        d = np.atleast_2d(displacement)
        return float(np.linalg.norm(d - d @ self.basis @ self.basis.T, axis=1).max())

    def as_dict(self) -> dict[str, list[list[float]] | list[float]]:
        return {"basis": self.basis.tolist(), "mean": self.mean.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, list[list[float]] | list[float]]) -> SpaceBasis:
        return cls(basis=np.array(d["basis"], dtype=float), mean=np.array(d["mean"], dtype=float))


def space_basis(robot: Robot, space: FeatureSpace, dims: int = 0, exclude: tuple[str, ...] | None = None,
                tol: float = 1e-6) -> SpaceBasis:
    """The first ``dims`` (0: all) columns of ``space`` in ``robot``'s joint order, rows of ``exclude`` (default: the
    punching arm) zeroed, re-orthonormalised (SVD; directions with singular value < ``tol`` dropped)."""
    exclude = punch_arm(robot).joints if exclude is None else exclude
    names = tuple(space.joint_names)
    known = [j for j in robot.joint_names if j in names and j not in exclude]
    if not known:
        raise InputError(f"[learn] punch: the feature space's joints {names[:3]}... share no joint with robot "
                         f"{robot.name!r} outside the right arm; build the space from this robot's trajectories",
                         robot=robot.name)
    comps = np.asarray(space.components, dtype=float)
    if not 1 <= (dims or comps.shape[1]) <= comps.shape[1]:
        raise InputError(f"[learn] punch: space_dims must be 0 or 1..{comps.shape[1]}, got {dims}", dims=dims)
    comps = comps[:, : dims or comps.shape[1]]
    w = np.zeros((robot.n, comps.shape[1]))
    mean = np.zeros(robot.n)
    for i, j in enumerate(robot.joint_names):
        if j in names:
            mean[i] = float(space.offset[names.index(j)])
            if j not in exclude:
                w[i] = comps[names.index(j)]
    u, s, _ = np.linalg.svd(w, full_matrices=False)
    keep = s > tol * max(float(s.max()), 1e-300)
    return SpaceBasis(basis=np.asarray(u[:, keep]), mean=mean)


class PunchController:
    """The kinematic CoM + punch controller of one episode (see the module docstring)."""

    def __init__(self, robot: Robot, settings: ControlConfig, punch: PunchMotionConfig,
                 space: SpaceBasis | None = None) -> None:
        self.robot = robot
        self.settings = settings
        self.punch = punch
        self.space = space
        punching = punch_arm(robot)
        self.scale = punching.length_scale
        """Factor on the punch reference's distances for this robot's arm (robot.toml [tasks.punch])."""
        arm = np.array([n in punching.joints for n in robot.joint_names])
        if space is not None:
            if space.basis.shape[0] != robot.n or np.abs(space.basis[arm]).max(initial=0.0) > 1e-12:
                raise InputError(f"[punch] the feature basis must be ({robot.n}, M) with zero right-arm rows; "
                                 f"got {space.basis.shape}; build it with space_basis()")
            self._b = np.hstack([space.basis, np.eye(robot.n)[:, arm]])
            self._z_inv_w: Vec = 1.0 / np.concatenate([np.full(space.basis.shape[1], settings.arm_body_cost),
                                                       np.ones(int(arm.sum()))])
        self.com_weights: Vec = np.where(arm, settings.com_arm_cost, 1.0)
        self.arm_weights: Vec = np.where(arm, 1.0, settings.arm_body_cost)
        self._com_inv_w: Vec = 1.0 / self.com_weights
        self._arm_inv_w: Vec = 1.0 / self.arm_weights
        self._kin = PunchKinematics(robot, punching.hand_frame, support="right")
        self._eye = np.eye(robot.n)
        self._model: Any = robot.model
        self._cj: Vec = np.zeros((9, robot.n))
        self._pj: Vec = np.zeros((robot.n, 9))
        self.line = com_line(settings.phi)
        self._body: Vec = ~arm if space is not None else np.zeros(robot.n, bool)
        self._lo = robot.lower + settings.limit_margin
        self._hi = robot.upper - settings.limit_margin
        self.q: Vec = np.zeros(robot.nq)
        self.com_ref: Vec = np.zeros(3)
        self.com0: Vec = np.zeros(3)
        self.hand0: Vec = np.zeros(3)

    def reset(self, q0: Vec) -> None:
        self.q = np.array(q0, dtype=float)
        self.com0 = self.robot.com(self.q)
        self.com_ref = self.com0.copy()
        self.hand0 = hand_relative(self.robot, self.q)[0]

    def line_offset(self) -> float:
        """Signed distance [m] of the CoM reference from the start along the line."""
        return float(self.line @ (self.com_ref - self.com0))

    def joint_rates(self, t: float, speed: float) -> tuple[Vec, Vec]:
        """(q̇ (n,), v (nv,)) at the current kinematic state for the CoM speed ``speed`` [m/s] along the line.

        In the weighted mode by one compiled call (:func:`~plugins.punch.compiled_rates.weighted_rates`), or by
        :meth:`lapack_rates` where that declines (singular or ill-conditioned normal equations)."""
        kin = self._kin
        kin.update(self.q)
        if self.space is not None:
            return self._feature_rates(t, speed)
        s = self.settings
        com_vel = self.line * speed + s.com_gain * (self.com_ref - kin.com)
        hand_vel, j_ra = self._hand_velocity(t)
        v = np.empty(self.robot.nv)
        if weighted_rates(kin.j_support, kin.j_stack, j_ra, com_vel, hand_vel, self._com_inv_w, self._arm_inv_w,
                          s.damping, v):
            return np.array(v[6:]), v
        return self.lapack_rates(t, speed)

    def lapack_rates(self, t: float, speed: float) -> tuple[Vec, Vec]:
        """:meth:`joint_rates` of the weighted mode by NumPy products and LAPACK solves (the SVD where the normal
        equations are ill-conditioned), at the kinematic state of the last :meth:`joint_rates`."""
        kin = self._kin
        s, inv_w, cj, pj = self.settings, self._com_inv_w, self._cj, self._pj
        # the double-support reduction (double_support_from_jacobians) without its n × n projector N = I − C⁺ C:
        # every product with N is applied as x − C⁺ (C x). cj = [C; J_ds] (9, n), pj = [C⁺ | J_ds⁺] (n, 9).
        js = kin.j_support
        _, _, solved, info = _DGESV(js[:, :6], js[:, 6:])
        if info != 0:
            raise InputError("[punch] the support sole's base Jacobian is singular at this posture")
        base: Vec = -solved
        reduced = kin.j_stack[:, 6:] + kin.j_stack[:, :6] @ base  # [C; J_C,s]
        constraint, com = reduced[:6], reduced[6:]
        cj[:6] = constraint
        cp = pj[:, :6] = damped_right_inverse(constraint, inv_w, 0.0)
        np.subtract(com, (com @ cp) @ constraint, out=cj[6:])  # J_ds = J_C,s N
        com_vel = self.line * speed + s.com_gain * (self.com_ref - kin.com)
        jp = pj[:, 6:] = damped_right_inverse(cj[6:], inv_w, s.damping)
        qd1 = jp @ com_vel
        # P = N (I − J_ds⁺ J_ds) = N − J_ds⁺ J_ds (N J_ds⁺ = J_ds⁺ for the W-weighted N) = I − pj cj, never formed
        hand_vel, j_ra = self._hand_velocity(t)
        j_proj = j_ra - (j_ra @ pj) @ cj
        k = damped_right_inverse(j_proj, self._arm_inv_w, s.damping) @ (hand_vel - j_ra @ qd1)
        qd = qd1 + k - pj @ (cj @ k)
        return qd, np.concatenate([base @ qd, qd])

    def _hand_velocity(self, t: float) -> tuple[Vec, Vec]:
        """(desired hand velocity (3,), hand Jacobian (3, n)) of the punch task, pelvis frame, from the kinematics
        of the current step."""
        r, (ref, ref_dot), g = self._kin.hand, self.punch.reference(t), self.settings.hand_gain
        ref, ref_dot = self.scale * ref, self.scale * ref_dot
        hand_vel = np.array([ref_dot + g * (ref - r[0]), g * (self.hand0[1] - r[1]), g * (self.hand0[2] - r[2])])
        return hand_vel, self._kin.j_hand

    def _feature_rates(self, t: float, speed: float, frozen: Vec | None = None) -> tuple[Vec, Vec]:
        """Feature-space mode of :meth:`joint_rates` (module docstring); ``frozen`` (n,) bool marks body joints held
        still (at their limits) as equality constraints q̇_j = 0, so the motion stays inside span(W)."""
        s, kin = self.settings, self._kin
        assert self.space is not None
        w, b = self.space.basis, self._b
        m = w.shape[1]
        ds = double_support_from_jacobians(kin.j_support, kin.j_other, kin.j_com, None)
        com_vel = self.line * speed + s.com_gain * (self.com_ref - kin.com)
        constraint = ds.constraint if frozen is None or not frozen.any() else \
            np.vstack([ds.constraint, self._eye[frozen]])
        # CoM task in the feature space with the left sole (and any frozen joint) held inside it
        cw = constraint @ w
        n_f = np.eye(m) - gram_pinv(cw) @ cw
        j_f = ds.com @ w @ n_f
        j_fp = n_f @ gram_pinv(j_f, None, s.damping)
        y1 = j_fp @ com_vel
        if s.space_posture_gain > 0:
            xi = s.space_posture_gain * (w.T @ (self.space.mean - self.q[7:]))
            y1 = y1 + n_f @ (xi - j_fp @ (j_f @ xi))
        z1 = np.concatenate([y1, np.zeros(b.shape[1] - m)])
        # the punch in z = [ẏ, q̇_arm], in the null space of the soles and the CoM
        cz = constraint @ b
        n_z = np.eye(b.shape[1]) - gram_pinv(cz) @ cz
        j_z = ds.com @ b @ n_z
        proj = n_z @ (np.eye(b.shape[1]) - gram_pinv(j_z, None, s.damping) @ j_z)
        hand_vel, j_ra = self._hand_velocity(t)
        jb = j_ra @ b
        k = gram_pinv(jb @ proj, self._z_inv_w, s.damping) @ (hand_vel - jb @ z1)
        qd = b @ (z1 + proj @ k)
        return qd, np.concatenate([ds.base @ qd, qd])

    def step(self, t: float, speed: float, dt: float) -> Vec:
        """Advance the kinematic model by ``dt`` at time ``t``; returns the joint targets (n,).

        Joints are kept inside their limits (less ``limit_margin``). In the weighted pseudo-inverse mode a joint
        that would cross one is clipped. In the feature-space mode clipping a body joint would move the body out
        of span(W), so a body joint that would cross its limit is frozen instead (an equality constraint
        q̇_j = 0, added until no body joint crosses; at most one pass per body joint) and the step is solved
        again; only the right arm, which lies outside the space, is still clipped.
        """
        self.com_ref = self.com_ref + self.line * speed * dt
        _, v = self.joint_rates(t, speed)
        q = np.asarray(pin.integrate(self._model, self.q, v * dt))  # Robot.integrate without its conversions
        if self.space is not None:
            frozen = np.zeros(self.robot.n, bool)
            while True:
                over = self._body & ~frozen & ((q[7:] < self._lo) | (q[7:] > self._hi))
                if not over.any():
                    break
                frozen |= over
                _, v = self._feature_rates(t, speed, frozen)
                q = self.robot.integrate(self.q, v * dt)
        joints = q[7:]
        np.minimum(np.maximum(joints, self._lo, out=joints), self._hi, out=joints)  # np.clip, in place
        self.q = q
        return np.array(q[7:])
