"""Whole-body inverse kinematics of a walking frame: both soles' full poses, the CoM and the base orientation.

The legs and the floating base are solved for; every other joint (waist, arms) is frozen at the angle it is
given. With ``L`` leg joints the unknowns are the base velocity (6) and the leg joint rates (L); the tasks
(:mod:`pipeline.robot.ik.tasks`, all soft with weight 1) are the left and right sole placements
(:class:`~pipeline.robot.ik.tasks.FramePose`, 6 each), the CoM position (3) and the base orientation (3): for a
12-joint biped a square system, solved by :func:`pipeline.robot.ik.solver.solve` (damped Gauss–Newton with
Pinocchio's LOCAL_WORLD_ALIGNED Jacobians, so the stance sole does not slide while the CoM moves). The leg
joints' limits are box constraints of each step (a joint at its limit stops there and the others make up
what they can); an unreachable target shows as a residual, never silently.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.control.double_support import SIDES, sole_frames
from pipeline.errors import InputError
from pipeline.robot.ik import Com, Damping, FrameOrientation, FramePose, IKConfig, JointBounds, Kinematics, solve
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class WalkIKResult:
    q: Vec
    """(nq,) the solved configuration."""
    sole_error: float
    """[m] largest sole position error (rotation errors [rad] count alike)."""
    com_error: float
    """[m] CoM position error."""
    iterations: int
    """Gauss–Newton steps taken (the errors are measured after the last one)."""


class WalkIK:
    """Soles, CoM and base orientation of one robot by its legs and floating base; see the module docstring."""

    def __init__(self, robot: Robot, joints: Sequence[str] | None = None) -> None:
        self.robot = robot
        names = robot.joint_group("legs") if joints is None else tuple(joints)
        unknown = sorted(set(names) - set(robot.joint_names))
        if unknown:
            raise InputError(f"WalkIK: unknown joints {unknown}; the robot's joints are {', '.join(robot.joint_names)}")
        self.joints = names
        self._frozen = np.ones(robot.nv, dtype=bool)
        self._frozen[:6] = False
        self._frozen[[6 + robot.joint_names.index(j) for j in names]] = False
        self._kin = Kinematics(robot)
        self._soles = [FramePose(robot.frame_id(sole_frames(robot)[side])) for side in SIDES]
        self._com = Com(np.zeros(3))
        self._base = FrameOrientation(robot.frame_id(robot.description.base_body))
        self._damping = Damping(robot)
        self._bounds = [JointBounds(robot)]

    def solve(self, start: ArrayLike, soles: Sequence[pin.SE3], com: ArrayLike, base_rotation: ArrayLike,
              iterations: int = 20, tol: float = 1e-10, damping: float = 1e-8,
              max_step: float = 0.2) -> WalkIKResult:
        """The configuration reaching ``soles`` (left, right world placements), ``com`` (3,) [m] and
        ``base_rotation`` (3, 3), starting at ``start`` (nq,), whose non-leg joints it keeps; each Gauss–Newton
        step moves a joint by at most ``max_step`` [rad] (a far start then converges instead of diverging)."""
        x = as_array("start", start, shape=(self.robot.nq,))
        self._com.target = as_array("com", com, shape=(3,))
        self._base.target = as_array("base_rotation", base_rotation, shape=(3, 3))
        if len(soles) != 2:
            raise InputError(f"WalkIK: soles must be the (left, right) placements, got {len(soles)}")
        for task, goal in zip(self._soles, soles, strict=True):
            task.target = goal
        self._damping.weight = damping
        tasks = [*self._soles, self._com, self._base, self._damping]
        result = solve(self._kin, x, tasks, self._bounds,
                       IKConfig(iterations=iterations, tolerance=tol, max_step=max_step), frozen=self._frozen)
        left, right, com_err = result.residuals[:3]
        return WalkIKResult(q=result.q, sole_error=float(max(np.abs(left).max(), np.abs(right).max())),
                            com_error=float(np.linalg.norm(com_err)), iterations=result.steps)

    def com_sensitivity(self, q: ArrayLike) -> Vec:
        """(n, 2) [rad/m] the joint angle change per metre of horizontal CoM shift (x, y columns) at ``q`` (nq,)
        that keeps both soles' placements, the CoM height and the base orientation: the least-squares solution
        of the linearised tasks of :meth:`solve` (one Gauss–Newton step of a shifted CoM target); zero for the
        joints that are not solved for."""
        x = as_array("q", q, shape=(self.robot.nq,))
        m, d = self.robot.model, self._kin.data
        self._kin.update(x)
        rows = [self._kin.frame_jacobian(task.frame) for task in self._soles]
        rows += [np.array(pin.jacobianCenterOfMass(m, d, x, False)), self._kin.frame_jacobian(self._base.frame)[3:]]
        jac = np.vstack(rows)[:, ~self._frozen]
        rhs = np.zeros((jac.shape[0], 2))
        rhs[12:14] = np.eye(2)  # the CoM's x and y rows
        dv = np.linalg.lstsq(jac, rhs, rcond=None)[0]
        out = np.zeros((self.robot.nv, 2))
        out[~self._frozen] = dv
        return out[6:]
