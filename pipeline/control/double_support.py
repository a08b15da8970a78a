"""CoM Jacobians of a floating-base humanoid standing on both feet (eq. 4.12, 4.15).

Two forms:

* :func:`com_feet_jacobian` is eq. 4.15 as printed: the 6 × n Jacobian of
  ``r = [r_C − r_rl, r_C − r_ll]`` (CoM from the right and left sole, position vectors from the base link,
  expressed in the base frame) with respect to the n joint angles. It holds for any base motion, but fixes
  neither foot's orientation: moving along it alone lets the soles tilt.
* :func:`com_jacobian_double_support` is the constrained Jacobian that keeps both soles fixed. With the
  *support* sole fixed in the world (6 constraints), the base velocity follows from the joint rates,
  ``v_b = −J_s,b⁻¹ J_s,j q̇``, and any world Jacobian J (m, nv) reduces to ``J_j + J_b B`` (m, n) with
  ``B = −J_s,b⁻¹ J_s,j`` (:meth:`DoubleSupportJacobian.reduce`). The *other* sole's 6-D velocity is then the
  closed-chain constraint ``C q̇ = 0``; its W-weighted null-space projector ``N = I − C_W⁺ C`` gives the
  double-support CoM Jacobian ``J_ds = J_C,s N`` (3, n). With the same weights W,
  ``q̇ = J_ds,W⁺ ċ + N (I − J_ds,W⁺ J_ds) k`` (eq. 4.13–4.15) moves the CoM at ċ and keeps both soles fixed
  (:meth:`DoubleSupportJacobian.joint_rates`); :meth:`DoubleSupportJacobian.velocity` adds the base velocity
  for ``Robot.integrate``.

:func:`double_support_from_jacobians` builds the same object from Jacobians already computed (one kinematic pass),
without input checks and with the projector from the normal equations (:func:`~pipeline.control.pseudo_inverse.
gram_pinv`), for control loops.

Velocities follow ``Robot``: ``v = [base linear (local), base angular (local), joint rates]``; frame Jacobians
are Pinocchio's LOCAL_WORLD_ALIGNED (linear rows first).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from pipeline.control._arrays import as_array, diagonal_weights, weight_matrix
from pipeline.control.pseudo_inverse import gram_pinv, null_space_projector, weighted_pinv
from pipeline.errors import InputError
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

SIDES = ("left", "right")
_EYES: dict[int, Vec] = {}
_dgesv: Any = lapack.dgesv


def sole_frames(robot: Robot) -> dict[str, str]:
    """Frame names of the left and right soles (keypoints ``left_foot``/``right_foot`` of robot.toml)."""
    return {side: robot.keypoint_frame(f"{side}_foot") for side in SIDES}


def com_feet_jacobian(robot: Robot, q: ArrayLike) -> Vec:
    """Eq. 4.15's ``J = [J_C − J_rl; J_C − J_ll]`` (6, n): CoM from the right, then left sole, base frame.

    Rows 0–2 are d(R_bᵀ (c − p_r))/dq_j, rows 3–5 d(R_bᵀ (c − p_l))/dq_j, for the n joints (base fixed).
    """
    q = np.asarray(q, dtype=float)
    frames = sole_frames(robot)
    jc = robot.com_jacobian(q)[:, 6:]
    rot = robot.frame_placement(robot.description.base_body, q)[1]
    rows = [jc - robot.frame_jacobian(frames[side], q)[:3, 6:] for side in ("right", "left")]
    return np.vstack([rot.T @ r for r in rows])


@dataclass(frozen=True)
class DoubleSupportJacobian:
    """Jacobians of one configuration with the support sole fixed and the other sole constrained.

    Every matrix maps the n joint rates ``q̇`` (the base velocity is eliminated).
    """

    support: str
    """Sole fixed in the world to eliminate the base: ``"left"`` or ``"right"``."""
    base: Vec
    """(6, n) base velocity ``v[:6]`` per joint rate: ``−J_s,b⁻¹ J_s,j``."""
    com: Vec
    """(3, n) world CoM velocity per joint rate with the support sole fixed [m/rad]."""
    constraint: Vec
    """(6, n) world velocity of the other sole (linear, angular) with the support sole fixed."""
    projector: Vec
    """(n, n) ``I − C_W⁺ C``: joint rates in it keep the other sole fixed too."""
    constrained: Vec
    """(3, n) ``com @ projector``: the double-support CoM Jacobian."""
    weights: Vec | None
    """(n,) diagonal or (n, n) weighting matrix W of the projector and of :meth:`joint_rates`, None for the identity."""

    def reduce(self, jacobian: ArrayLike) -> Vec:
        """A world Jacobian (m, nv) as a joint-space Jacobian (m, n) with the support sole fixed."""
        n = self.base.shape[1]
        j = as_array("jacobian", jacobian, shape=(None, n + 6))
        return np.asarray(j[:, 6:] + j[:, :6] @ self.base)

    def velocity(self, joint_rates: ArrayLike) -> Vec:
        """Full velocity (nv,) ``[v_b, q̇]`` for ``Robot.integrate`` from joint rates (n,)."""
        qd = as_array("joint_rates", joint_rates, shape=(self.base.shape[1],))
        return np.concatenate([self.base @ qd, qd])

    def joint_rates(self, com_velocity: ArrayLike, k: ArrayLike | None = None, damping: float = 0.0) -> Vec:
        """``q̇ = J_ds⁺ ċ + N (I − J_ds⁺ J_ds) k`` (n,): CoM at ċ (3,) [m/s], both soles fixed (eq. 4.13–4.15)."""
        c = as_array("com_velocity", com_velocity, shape=(3,))
        jp = weighted_pinv(self.constrained, self.weights, damping)
        qd = jp @ c
        if k is not None:
            kk = as_array("k", k, shape=(self.base.shape[1],))
            qd = qd + self.projector @ (kk - jp @ (self.constrained @ kk))
        return np.asarray(qd)


def com_jacobian_double_support(robot: Robot, q: ArrayLike, weights: ArrayLike | None = None,
                                support: str = "right") -> DoubleSupportJacobian:
    """The double-support CoM Jacobian of ``robot`` at ``q`` (see the module docstring).

    ``weights``: None, n joint weights or an (n, n) SPD matrix (eq. 4.14); the same W must be used to invert
    ``constrained`` for the soles to stay fixed, which :meth:`DoubleSupportJacobian.joint_rates` does.
    """
    if support not in SIDES:
        raise InputError(f"com_jacobian_double_support: support must be 'left' or 'right', got {support!r}",
                         support=support)
    q = as_array("q", q, shape=(robot.nq,))
    frames = sole_frames(robot)
    other = "left" if support == "right" else "right"
    j_support = robot.frame_jacobian(frames[support], q)
    j_other = robot.frame_jacobian(frames[other], q)
    j_com = robot.com_jacobian(q)
    base = np.asarray(-np.linalg.solve(j_support[:, :6], j_support[:, 6:]), dtype=float)
    w = diagonal_weights(weights, robot.n) if weights is not None and np.ndim(weights) == 1 else \
        weight_matrix(weights, robot.n)

    def reduce(j: Vec) -> Vec:
        return np.asarray(j[:, 6:] + j[:, :6] @ base)

    com = reduce(j_com)
    constraint = reduce(j_other)
    projector = null_space_projector(constraint, w)
    return DoubleSupportJacobian(support=support, base=base, com=com, constraint=constraint, projector=projector,
                                 constrained=com @ projector, weights=w)


def double_support_from_jacobians(support_jacobian: Vec, other_jacobian: Vec, com_jacobian: Vec,
                                  inv_weights: Vec | None = None, support: str = "right") -> DoubleSupportJacobian:
    """:func:`com_jacobian_double_support` from the world-aligned Jacobians (6, nv), (6, nv), (3, nv) of the support
    sole, the other sole and the CoM at one configuration, for control loops: nothing is checked, and the
    projector ``I − C_W⁺ C`` uses :func:`~pipeline.control.pseudo_inverse.gram_pinv` (equal up to rounding).

    ``inv_weights``: reciprocals (n,) of the diagonal weights W, or None (W = I); the result's ``weights`` is W.
    """
    _, _, solved, info = _dgesv(support_jacobian[:, :6], support_jacobian[:, 6:])  # LAPACK's, as np.linalg.solve
    if info != 0:
        raise InputError("double_support_from_jacobians: the support sole's base Jacobian is singular")
    base: Vec = -solved
    com = com_jacobian[:, 6:] + com_jacobian[:, :6] @ base
    constraint = other_jacobian[:, 6:] + other_jacobian[:, :6] @ base
    n = base.shape[1]
    eye = _EYES.get(n)
    if eye is None:
        eye = _EYES[n] = np.eye(n)
    projector = eye - gram_pinv(constraint, inv_weights) @ constraint
    weights = None if inv_weights is None else 1.0 / inv_weights
    return DoubleSupportJacobian(support=support, base=base, com=com, constraint=constraint, projector=projector,
                                 constrained=com @ projector, weights=weights)
