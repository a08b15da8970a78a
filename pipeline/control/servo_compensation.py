"""Compliance compensation for position servos: hold a pose against gravity by offsetting the targets.

A position servo ``τ = k_p (u − q) − k_v q̇`` only makes torque by being deflected: at rest it holds ``q``
with ``u = q + τ / k_p``. For a floating-base robot standing on its soles, the torques that hold ``q``
statically are (Pinocchio's generalised gravity ``g(q)``, sole Jacobians ``J_c`` stacked, contact wrenches
``f``)::

    g(q) = J_cᵀ f + [0; τ]      →   f: the least-norm solution of the 6 base rows  J_c,bᵀ f = g_b(q),
                                     τ = g_j(q) − J_c,jᵀ f

With one sole on the ground ``f`` is unique; with two the least-norm wrench splits the load (the
dissertation's robots, like HOAP-2, have no force control to do better). :class:`StaticTorques` returns τ
(the contact balance is :func:`pipeline.robot.feasibility.contact_torques`, the preflight's too),
:func:`servo_offsets` the target offsets ``τ / k_p``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.errors import InputError
from pipeline.robot.feasibility import contact_torques
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


class StaticTorques:
    """Joint torques (n,) [N·m] that hold a configuration of ``robot`` at rest on its stance soles."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._data = robot.model.createData()

    def __call__(self, q: ArrayLike, stance: tuple[bool, bool], v: ArrayLike | None = None,
                 a: ArrayLike | None = None) -> Vec:
        """Torques at ``q`` (nq,); with velocity ``v`` and acceleration ``a`` (nv,) the inverse dynamics
        ``M a + h`` replace gravity (the same least-norm contact wrench then balances them)."""
        if len(stance) != 2 or not any(stance):
            raise InputError(f"StaticTorques: stance must name at least one sole on the ground as (left, right), "
                             f"got {stance!r}", stance=stance)
        m, d = self.robot.model, self._data
        q = as_array("q", q, shape=(self.robot.nq,))
        if v is None or a is None:
            g = np.array(pin.computeGeneralizedGravity(m, d, q))
        else:
            g = np.array(pin.rnea(m, d, q, as_array("v", v, shape=(self.robot.nv,)),
                                  as_array("a", a, shape=(self.robot.nv,))))
        return np.asarray(contact_torques(self.robot, d, q, g[:, None], stance)[:, 0])


def servo_offsets(torques: ArrayLike, kp: ArrayLike, kv: ArrayLike | None = None,
                  joint_velocity: ArrayLike | None = None) -> Vec:
    """Target offsets ``(τ + k_v q̇) / k_p`` [rad] (..., n) for servo gains ``kp`` (n,) [N·m/rad] and, when
    given, damping ``kv`` (n,) [N·m·s/rad] at joint velocities ``joint_velocity`` (..., n) [rad/s]."""
    k = as_array("kp", kp, ndim=1)
    if np.any(k <= 0):
        raise InputError(f"servo_offsets: servo gains must be > 0, got min {k.min()}", name="kp")
    tau = as_array("torques", torques)
    if kv is not None and joint_velocity is not None:
        tau = tau + as_array("kv", kv, ndim=1) * as_array("joint_velocity", joint_velocity)
    return np.asarray(tau / k)
