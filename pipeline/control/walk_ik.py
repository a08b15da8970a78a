"""Whole-body inverse kinematics of a walking frame: both soles' full poses, the CoM and the base orientation.

The legs and the floating base are solved for; every other joint (waist, arms) keeps the angle it is given.
With ``L`` leg joints the unknowns are the base velocity (6) and the leg joint rates (L); the tasks are the
left and right sole placements (6 each), the CoM position (3) and the base orientation (3): for a 12-joint
biped a square system, solved by damped Gauss–Newton with Pinocchio's LOCAL_WORLD_ALIGNED Jacobians (so the
stance sole does not slide while the CoM moves). A leg joint that would leave its limits is clipped to them
and the frame's residual is reported, so an unreachable target shows as a residual, never silently.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.control.com_shift import leg_joints
from pipeline.control.double_support import SIDES, sole_frames
from pipeline.errors import InputError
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
        names = leg_joints(robot) if joints is None else tuple(joints)
        unknown = sorted(set(names) - set(robot.joint_names))
        if unknown:
            raise InputError(f"WalkIK: unknown joints {unknown}; the robot's joints are {', '.join(robot.joint_names)}")
        self.joints = names
        self._cols = np.concatenate([np.arange(6), [6 + robot.joint_names.index(j) for j in names]])
        self._soles = [robot.frame_id(sole_frames(robot)[side]) for side in SIDES]
        self._base = robot.frame_id(robot.description.base_body)
        self._data = robot.model.createData()

    def solve(self, start: ArrayLike, soles: Sequence[pin.SE3], com: ArrayLike, base_rotation: ArrayLike,
              iterations: int = 20, tol: float = 1e-10, damping: float = 1e-8,
              max_step: float = 0.2) -> WalkIKResult:
        """The configuration reaching ``soles`` (left, right world placements), ``com`` (3,) [m] and
        ``base_rotation`` (3, 3), starting at ``start`` (nq,), whose non-leg joints it keeps; each Gauss–Newton
        step moves a joint by at most ``max_step`` [rad] (a far start then converges instead of diverging)."""
        robot, m, d = self.robot, self.robot.model, self._data
        x = as_array("start", start, shape=(robot.nq,)).copy()
        target = as_array("com", com, shape=(3,))
        rot_target = as_array("base_rotation", base_rotation, shape=(3, 3))
        lower, upper = robot.lower, robot.upper
        legs = self._cols[6:] - 6
        sole_err = com_err = float("inf")
        done = 0
        for done in range(iterations + 1):  # the last pass only measures the errors
            pin.computeJointJacobians(m, d, x)
            pin.updateFramePlacements(m, d)
            rows, errs = [], []
            for f, goal in zip(self._soles, soles, strict=True):
                now = d.oMf[f]
                errs.append(np.concatenate([goal.translation - now.translation,
                                            pin.log3(goal.rotation @ now.rotation.T)]))
                rows.append(pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED))
            c = np.array(pin.centerOfMass(m, d, x))
            rows.append(np.array(pin.jacobianCenterOfMass(m, d, x, False)))
            errs.append(target - c)
            rows.append(np.array(pin.getFrameJacobian(m, d, self._base, pin.LOCAL_WORLD_ALIGNED))[3:])
            errs.append(pin.log3(rot_target @ d.oMf[self._base].rotation.T))
            err = np.concatenate(errs)
            sole_err = float(np.max(np.abs(err[:12])))
            com_err = float(np.linalg.norm(err[12:15]))
            if max(sole_err, com_err, float(np.max(np.abs(err[15:])))) < tol or done == iterations:
                break
            jac = np.vstack(rows)[:, self._cols]
            step = np.linalg.solve(jac.T @ jac + damping * np.eye(len(self._cols)), jac.T @ err)
            biggest = float(np.max(np.abs(step[6:])))
            if biggest > max_step:
                step *= max_step / biggest
            v = np.zeros(robot.nv)
            v[self._cols] = step
            x = robot.integrate(x, v)
            x[7 + legs] = np.clip(x[7 + legs], lower[legs], upper[legs])
        return WalkIKResult(q=x, sole_error=sole_err, com_error=com_err, iterations=done)
