"""Rows of a run of frame tasks at once: the Jacobians of every :class:`~.tasks.FramePosition` (or
:class:`~.tasks.FrameOrientation`) of a contiguous run of tasks from the one joint-Jacobian matrix, in a few
array operations instead of one Pinocchio call per task.

After :meth:`~.tasks.Kinematics.update` (``computeJointJacobians``), ``data.J`` holds every joint's spatial
Jacobian in world axes at the world origin, ``[v_O; ω]``. A frame's LOCAL_WORLD_ALIGNED Jacobian is then, over
the velocity variables of the joints that support the frame (zero elsewhere), ``[v_O − p × ω; ω]`` with ``p`` the
frame's world position: the arithmetic of ``pinocchio.getFrameJacobian`` (the same operations in the same order,
so the rows agree bit for bit; tests/robot/test_ik_speed.py). The joint Jacobian and the placements are read
through live views of the Pinocchio data (:meth:`~.tasks.Kinematics.translation`), so nothing is fetched from
Pinocchio per task and iteration. The residuals are the tasks' own (:meth:`~.tasks.Task.compute`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.robot.ik.tasks import FrameOrientation, FramePosition, Kinematics, Task

Vec = NDArray[np.float64]


def batched(task: Task) -> bool:
    """True for the task types whose rows :class:`PointRows` / :class:`OrientationRows` compute (exact types:
    a subclass may compute something else)."""
    return type(task) in (FramePosition, FrameOrientation)


class PointRows:
    """The 3 rows each of ``tasks`` (FramePosition), written into ``jac`` (3P, nv) and ``err`` (3P,)."""

    def __init__(self, kin: Kinematics, tasks: Sequence[FramePosition], jac: Vec, err: Vec) -> None:
        self.tasks = list(tasks)
        p = len(self.tasks)
        self._jac = jac.reshape(p, 3, kin.nv)  # views of the solver's stacked arrays
        self._err = err.reshape(p, 3)
        self._mask = np.array([kin.support_mask(t.frame) for t in self.tasks], dtype=float)  # (P, nv)
        self._pos_views = [kin.translation(t.frame) for t in self.tasks]
        self._pos = np.empty((p, 3))
        self._target = np.empty((p, 3))
        self._joint_jac = kin.joint_jacobian()
        self._tmp = np.empty((p, kin.nv))

    def load_targets(self) -> None:
        """Copy the tasks' targets (once per solve: they are fixed during it)."""
        for k, t in enumerate(self.tasks):
            self._target[k] = t.target

    def compute(self) -> None:
        """Jacobian rows and residuals ``target − p`` at the current placements."""
        pos, jac, tmp, j = self._pos, self._jac, self._tmp, self._joint_jac
        for k, view in enumerate(self._pos_views):
            pos[k] = view
        np.subtract(self._target, pos, out=self._err)
        px, py, pz = pos[:, 0:1], pos[:, 1:2], pos[:, 2:3]
        wx, wy, wz = j[3], j[4], j[5]
        for axis, (a, wa, b, wb) in enumerate(((py, wz, pz, wy), (pz, wx, px, wz), (px, wy, py, wx))):
            out = jac[:, axis]
            np.multiply(a, wa, out=out)  # (p × ω)_axis = a·wa − b·wb
            np.multiply(b, wb, out=tmp)
            np.subtract(out, tmp, out=out)
            np.subtract(j[axis], out, out=out)  # v_O − p × ω
            np.multiply(out, self._mask, out=out)


class OrientationRows:
    """The 3 rows each of ``tasks`` (FrameOrientation): Jacobian ``ω`` rows, residual ``R log(Rᵀ R̄)``."""

    def __init__(self, kin: Kinematics, tasks: Sequence[FrameOrientation], jac: Vec, err: Vec) -> None:
        self.tasks = list(tasks)
        p = len(self.tasks)
        self._jac = jac.reshape(p, 3, kin.nv)
        self._err = err.reshape(p, 3)
        self._mask = np.array([kin.support_mask(t.frame) for t in self.tasks], dtype=float)[:, None, :]
        self._rot_views = [kin.rotation(t.frame) for t in self.tasks]
        self._angular = kin.joint_jacobian()[3:]
        self._targets: list[Vec] = []

    def load_targets(self) -> None:
        """Keep the tasks' targets (once per solve)."""
        self._targets = [np.asarray(t.target, dtype=float) for t in self.tasks]

    def compute(self) -> None:
        np.multiply(self._angular[None], self._mask, out=self._jac)
        for k, rot in enumerate(self._rot_views):
            self._err[k] = rot @ pin.log3(rot.T @ self._targets[k])
