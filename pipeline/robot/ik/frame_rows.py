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
        self._mask = np.array([kin.support_mask(t.frame) for t in self.tasks], dtype=float)[:, None, :]  # (P,1,nv)
        self._frames = np.array([t.frame for t in self.tasks], dtype=np.intp)
        self._table = kin.frame_translations()  # every frame's position, one live view (None: one view each)
        self._pos_views = [kin.translation(t.frame) for t in self.tasks]
        self._pos = np.empty((p, 3))
        self._target = np.empty((p, 3))
        self._joint_jac = kin.joint_jacobian()
        self._a = np.empty((p, 3, kin.nv))
        self._b = np.empty((p, 3, kin.nv))

    def load_targets(self) -> None:
        """Copy the tasks' targets (once per solve: they are fixed during it)."""
        self._target[:] = [t.target for t in self.tasks]

    def compute(self) -> None:
        """Jacobian rows and residuals ``target − p`` at the current placements."""
        pos, j, a, b = self._pos, self._joint_jac, self._a, self._b
        if self._table is not None:
            np.take(self._table, self._frames, axis=0, out=pos)
        else:
            for k, view in enumerate(self._pos_views):
                pos[k] = view
        np.subtract(self._target, pos, out=self._err)
        # (p × ω) per axis x, y, z: p_y ω_z − p_z ω_y, p_z ω_x − p_x ω_z, p_x ω_y − p_y ω_x
        np.multiply(pos[:, _NEXT, None], j[_AFTER + 3][None], out=a)
        np.multiply(pos[:, _AFTER, None], j[_NEXT + 3][None], out=b)
        np.subtract(a, b, out=a)
        np.subtract(j[None, :3], a, out=self._jac)  # v_O − p × ω
        np.multiply(self._jac, self._mask, out=self._jac)


_NEXT = np.array([1, 2, 0])
_AFTER = np.array([2, 0, 1])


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
