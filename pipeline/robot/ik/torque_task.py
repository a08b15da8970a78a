"""Torque relief: an IK task that pulls the static joint torques of a pose back under a cap.

The static torques are :func:`pipeline.robot.feasibility.static_torques`, the one definition the preflight checks
(gravity, the base wrench split over the soles on the ground), held at the contacts of the pose where
:meth:`StaticTorque.activate` was called (``stance``), so the task is smooth in ``q``. Its rows are the actuated
joints; a row is active (weight ``weight``) when :meth:`StaticTorque.activate` found the joint's static torque over
its ``cap`` (e.g. :func:`pipeline.robot.feasibility.planning_torque` of the limit), and its residual is
``(±cap − τ_j(q)) / limit_j`` (the sign of the torque found: held at the cap, an active inequality), so a weight is
per fraction of the limit. The other rows have weight 0. The Jacobian is by forward differences of
``static_torques`` in each velocity direction (``q ⊕ h e_i``), ``nv`` evaluations per step: meant for the few
frames that need it, not every frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError
from pipeline.robot import feasibility
from pipeline.robot.ik.tasks import Kinematics, Task
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]
STEP = 1e-6
"""[rad or m] forward-difference step of the Jacobian."""


class StaticTorque(Task):
    """Static actuated torques within ``cap`` (n,) [N m], rows scaled by ``limit`` (n,) [N m]; see the module."""

    def __init__(self, robot: Robot, limit: ArrayLike, cap: ArrayLike, *, weight: float = 1e3,
                 contact_height: float = feasibility.CONTACT_HEIGHT) -> None:
        super().__init__(robot.n, weight=0.0, converge=False)
        self.robot = robot
        self.limit = np.broadcast_to(np.asarray(limit, dtype=float), (robot.n,)).copy()
        self.cap = np.broadcast_to(np.asarray(cap, dtype=float), (robot.n,)).copy()
        if not (np.all(self.limit > 0) and np.all(np.isfinite(self.limit)) and np.all(self.cap > 0)
                and np.all(self.cap <= self.limit)):
            raise InputError(f"StaticTorque: limits {self.limit} must be finite and > 0, caps {self.cap} in "
                             "(0, limit]")
        self.active_weight = float(weight)
        self.contact_height = contact_height
        self.stance: list[bool] = [False, False]
        self.active = np.zeros(robot.n, dtype=bool)
        self._sign = np.zeros(robot.n)
        self._data = robot.model.createData()

    def torques(self, q: Vec, stance: Sequence[bool] | None = None) -> Vec:
        """(n,) [N m] the static torques at ``q`` on ``stance`` (None: the soles on the ground at ``q``)."""
        return feasibility.static_torques(self.robot, self._data, q, stance, self.contact_height)

    def over(self, q: Vec, slack: float = 0.0) -> Vec:
        """(n,) bool: the joints whose static torque at ``q`` (on the soles on the ground) is over their cap by more
        than ``slack`` times their limit."""
        return np.asarray(np.abs(self.torques(q)) > self.cap + slack * self.limit)

    def activate(self, q: Vec, keep: bool = False) -> bool:
        """Take the contacts at ``q`` and make the rows of the joints over their cap there active (with ``keep``,
        the rows active before stay so); False, and every row off, when none is over."""
        self.stance = feasibility.soles_on_ground(self.robot, self._data, q, self.contact_height)
        tau = self.torques(q, self.stance)
        over = np.abs(tau) > self.cap
        if keep:
            over |= self.active
            self._sign = np.where(self.active, self._sign, np.sign(tau))
        else:
            self._sign = np.sign(tau)
        self.active = over
        self.weight = np.where(over, self.active_weight, 0.0)
        return bool(over.any())

    def deactivate(self) -> None:
        """Every row off (weight 0)."""
        self.active[:] = False
        self.weight = 0.0

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        jac[:] = 0.0
        err[:] = 0.0
        rows = np.flatnonzero(self.active)
        if not rows.size:
            return
        model = self.robot.model
        tau = self.torques(q, self.stance)
        scale = 1.0 / self.limit[rows]
        err[rows] = (self._sign[rows] * self.cap[rows] - tau[rows]) * scale
        step = np.zeros(self.robot.nv)
        for i in range(self.robot.nv):
            step[i] = STEP
            moved = self.torques(pin.integrate(model, q, step), self.stance)
            step[i] = 0.0
            jac[rows, i] = (moved[rows] - tau[rows]) * (scale / STEP)
