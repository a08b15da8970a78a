"""Move the CoM with the legs while both soles stay where they are and the base keeps its orientation.

Tasks (:mod:`pipeline.robot.ik.tasks`, Pinocchio's LOCAL_WORLD_ALIGNED Jacobians over the velocity ``v``):

* hard (the primary level): the placement (6 rows each) of the soles on the ground and the horizontal CoM
  (2) reach their targets;
* soft (the secondary level, eq. 4.24): the placement of a sole in the air and the base orientation (3)
  reach theirs, minimised within the primary (a swing foot gives way before a stance foot does).

:meth:`ComShifter.shift_com` solves them by :func:`pipeline.robot.ik.solver.solve` (its docstring compares
that solve with eq. 4.24's task priority). The CoM height is left free: a straight stance knee cannot
lengthen the leg, so demanding a fixed height as well makes the problem singular exactly where a walk needs
it most (heel strike). The joint limits are box constraints of each step; each Gauss–Newton step moves a
joint by at most ``max_step`` [rad]. Joints outside ``joints`` are frozen (with the default, the 12 leg
joints, the arms and waist keep their angles).

:meth:`ComShifter.shift_maps` gives the linear maps from a small CoM shift and a small base rotation to
joint offsets at one configuration, what an online stabiliser applies each control step: one weighted
pseudo-inverse (eq. 4.14), the joints outside ``joints`` weighted ``frozen_weight``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.control.double_support import SIDES, sole_frames
from pipeline.control.pseudo_inverse import weighted_pinv
from pipeline.errors import InputError
from pipeline.robot.ik import Com, Damping, FrameOrientation, FramePose, IKConfig, JointBounds, Kinematics, solve
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]
COM_SOFTENING, SOLE_SOFTENING = 1e-6, 1e-10
"""KKT softening of the hard CoM and stance-sole rows: where both cannot be met, the CoM gives way first."""


@dataclass(frozen=True)
class ComShiftResult:
    q: Vec
    """(nq,) configuration with the horizontal CoM at the target."""
    com_error: float
    """[m] remaining horizontal CoM distance to the target."""
    sole_error: float
    """[m] largest remaining sole displacement (position) from where it started."""
    iterations: int


class ComShifter:
    """CoM shifts of one robot with its soles fixed; see the module docstring."""

    def __init__(self, robot: Robot, joints: Sequence[str] | None = None, frozen_weight: float = 1e6) -> None:
        self.robot = robot
        names = robot.joint_group("legs") if joints is None else tuple(joints)
        unknown = sorted(set(names) - set(robot.joint_names))
        if unknown:
            raise InputError(f"ComShifter: unknown joints {unknown}; the robot's joints are "
                               f"{', '.join(robot.joint_names)}")
        self.joints = names
        w = np.full(robot.nv, frozen_weight)
        w[:6] = 1.0
        for name in names:
            w[6 + robot.joint_names.index(name)] = 1.0
        self.weights = w
        self.frozen_weight = float(frozen_weight)
        frames = sole_frames(robot)
        self._soles = [robot.frame_id(frames[side]) for side in SIDES]
        self._base = robot.frame_id(robot.description.base_body)
        self._data = robot.model.createData()
        self._kin = Kinematics(robot)
        self._frozen = np.ones(robot.nv, dtype=bool)  # shift_com: joints outside ``joints`` keep their angles
        self._frozen[:6] = False
        self._frozen[[6 + robot.joint_names.index(j) for j in names]] = False

    def _jacobians(self, q: Vec) -> tuple[Vec, Vec, list[pin.SE3], Vec, Vec]:
        m, d = self.robot.model, self._data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        soles = np.vstack([pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED) for f in self._soles])
        com = np.array(pin.centerOfMass(m, d, q))
        j_com = np.array(pin.jacobianCenterOfMass(m, d, q, False))
        base = np.array(pin.getFrameJacobian(m, d, self._base, pin.LOCAL_WORLD_ALIGNED))[3:]
        return np.vstack([soles, j_com]), base, [d.oMf[f].copy() for f in self._soles], com, \
            np.array(d.oMf[self._base].rotation)

    def _rows(self, stance: tuple[bool, bool]) -> tuple[list[int], list[int]]:
        """Rows of the 12 sole rows that belong to stance soles and to swing soles."""
        if len(stance) != 2 or not any(stance):
            raise InputError(f"ComShifter: stance must name at least one sole on the ground as (left, right), "
                             f"got {stance!r}", stance=stance)
        on = [r for side in (0, 1) if stance[side] for r in range(6 * side, 6 * side + 6)]
        off = [r for side in (0, 1) if not stance[side] for r in range(6 * side, 6 * side + 6)]
        return on, off

    def shift_com(self, q: ArrayLike, com_target: ArrayLike, stance: tuple[bool, bool] = (True, True),
                  start: ArrayLike | None = None,
                  sole_rotations: tuple[ArrayLike | None, ArrayLike | None] = (None, None),
                  iterations: int = 10, tol: float = 1e-9, max_step: float = 0.1,
                  damping: float = 1e-3) -> ComShiftResult:
        """The configuration with its horizontal CoM at ``com_target`` (2,) [m] and the soles and base
        orientation of ``q`` (nq,): the ``stance`` soles (left, right) as hard tasks, the others with the
        base orientation as soft ones. ``sole_rotations`` (3, 3) replace the orientation of ``q``'s left
        or right sole as its target. Gauss–Newton starts at ``start`` (default ``q``) and stops once the
        stance soles and the CoM are within ``tol`` (or after ``iterations`` steps)."""
        robot = self.robot
        q = as_array("q", q, shape=(robot.nq,))
        self._rows(stance)
        target = as_array("com_target", com_target, shape=(2,))
        _, _, soles0, _, rot0 = self._jacobians(q)
        for side, rotation in enumerate(sole_rotations):
            if rotation is not None:
                soles0[side] = pin.SE3(as_array("sole_rotations", rotation, shape=(3, 3)), soles0[side].translation)
        x = q if start is None else as_array("start", start, shape=(robot.nq,))
        soles = [FramePose(f, s0, hard=on, converge=on, softening=SOLE_SOFTENING)
                 for f, s0, on in zip(self._soles, soles0, stance, strict=True)]
        com = Com(target, axes=(0, 1), hard=True, softening=COM_SOFTENING)
        base = FrameOrientation(self._base, rot0, converge=False)
        result = solve(self._kin, x, [*soles, com, base, Damping(robot, damping)], [JointBounds(robot)],
                       IKConfig(iterations=iterations, tolerance=tol, max_step=max_step), frozen=self._frozen)
        sole_err = max(float(np.linalg.norm(result.residuals[side][:3])) for side in (0, 1) if stance[side])
        return ComShiftResult(q=result.q, com_error=float(np.linalg.norm(result.residuals[2])), sole_error=sole_err,
                              iterations=result.steps)

    def shift_maps(self, q: ArrayLike, stance: tuple[bool, bool] = (True, True), damping: float = 1e-3) -> Vec:
        """Joint offsets (n, 4) per ``[Δc_x, Δc_y, Δθ_x, Δθ_y]`` at ``q``, first order, the ``stance`` soles fixed
        (a swing sole moves with the body): columns 0–1 move the horizontal CoM [rad/m] with the base
        orientation kept, columns 2–3 turn the base about the world x and y axes [rad/rad] with the
        horizontal CoM kept."""
        q = as_array("q", q, shape=(self.robot.nq,))
        on, _ = self._rows(stance)
        jac, base, _, _, _ = self._jacobians(q)
        full = np.vstack([jac[on], jac[12:14], base])
        solution = weighted_pinv(full, self.weights, damping)
        return np.asarray(solution[6:, len(on):len(on) + 4])
