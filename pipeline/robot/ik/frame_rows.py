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

A group given ``frames``, a view of the solve's live frame ids (:func:`soft_weights`), skips a task whose id there is
−1 (soft, weight 0 in each of its rows: e.g. riley's chest orientation task of the trunk lean in most frames, a
keypoint missing in a frame): its rows keep what they held, and nothing of the step reads them
(:func:`.compiled_step.normal_equations` skips a row of weight 0).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from pipeline.robot.ik.tasks import FrameOrientation, FramePosition, Kinematics, Task

Vec = NDArray[np.float64]


def batched(task: Task) -> bool:
    """True for the task types whose rows :class:`PointRows` / :class:`OrientationRows` compute (exact types:
    a subclass may compute something else)."""
    return type(task) in (FramePosition, FrameOrientation)


class PointRows:
    """The 3 rows each of ``tasks`` (FramePosition), written into ``jac`` (3P, nv) and ``err`` (3P,)."""

    def __init__(self, kin: Kinematics, tasks: Sequence[FramePosition], jac: Vec, err: Vec,
                 frames: NDArray[np.intp] | None = None) -> None:
        """``frames``: (P,) the tasks' frame ids as the solve leaves them, −1 where a task is skipped (a view, read at
        each :meth:`compute`); None: the tasks' own, none skipped."""
        self.tasks = list(tasks)
        p = len(self.tasks)
        self._jac = jac.reshape(p, 3, kin.nv)  # views of the solver's stacked arrays
        self._err = err.reshape(p, 3)
        self._mask = np.array([kin.support_mask(t.frame) for t in self.tasks], dtype=float)[:, None, :]  # (P,1,nv)
        self._frames = np.array([t.frame for t in self.tasks], dtype=np.intp) if frames is None else frames
        self._table = kin.frame_translations()  # every frame's position, one live view (None: one view each)
        self._pos_views = [kin.translation(t.frame) for t in self.tasks]
        self._pos = np.empty((p, 3))
        self._target = np.empty((p, 3))
        self._joint_jac = kin.joint_jacobian()
        self._a = np.empty((p, 3, kin.nv))
        self._b = np.empty((p, 3, kin.nv))
        self._mask3 = np.ascontiguousarray(self._mask[:, 0, :])  # (P, nv)
        self._jac3 = self._jac

    def load_targets(self) -> None:
        """Copy the tasks' targets (once per solve: they are fixed during it)."""
        np.concatenate([t.target for t in self.tasks], out=self._target.reshape(-1))

    def compute(self) -> None:
        """Jacobian rows and residuals ``target − p`` at the current placements (compiled: but those of a task whose
        frame id is −1)."""
        if self._table is not None:
            _point_rows(self._table, self._frames, self._target, self._joint_jac, self._mask3, self._jac3, self._err)
            return
        pos, j, a, b = self._pos, self._joint_jac, self._a, self._b
        for k, view in enumerate(self._pos_views):
            pos[k] = view
        np.subtract(self._target, pos, out=self._err)
        # (p × ω) per axis x, y, z: p_y ω_z − p_z ω_y, p_z ω_x − p_x ω_z, p_x ω_y − p_y ω_x
        np.multiply(pos[:, _NEXT, None], j[_AFTER + 3][None], out=a)
        np.multiply(pos[:, _AFTER, None], j[_NEXT + 3][None], out=b)
        np.subtract(a, b, out=a)
        np.subtract(j[None, :3], a, out=self._jac)  # v_O − p × ω
        np.multiply(self._jac, self._mask, out=self._jac)


@njit(cache=True)
def _point_rows(table: Vec, frames: NDArray[np.intp], target: Vec, j: Vec, mask: Vec, jac: Vec,
                err: Vec) -> None:  # pragma: no cover - compiled
    """:meth:`PointRows.compute`'s arithmetic, element by element (the same operations: bit for bit); a task of
    frame id −1 left as it was."""
    nv = j.shape[1]
    for k in range(frames.shape[0]):
        f = frames[k]
        if f < 0:
            continue
        for ax in range(3):
            err[k, ax] = target[k, ax] - table[f, ax]
        for ax in range(3):
            nxt, aft = (ax + 1) % 3, (ax + 2) % 3
            p_n, p_a = table[f, nxt], table[f, aft]
            for v in range(nv):
                cross = p_n * j[aft + 3, v] - p_a * j[nxt + 3, v]
                jac[k, ax, v] = (j[ax, v] - cross) * mask[k, v]


_NEXT = np.array([1, 2, 0])
_AFTER = np.array([2, 0, 1])


class OrientationRows:
    """The 3 rows each of ``tasks`` (FrameOrientation): Jacobian ``ω`` rows, residual ``R log(Rᵀ R̄)``."""

    def __init__(self, kin: Kinematics, tasks: Sequence[FrameOrientation], jac: Vec, err: Vec,
                 frames: NDArray[np.intp] | None = None) -> None:
        """``frames``: as :class:`PointRows`'s."""
        self.tasks = list(tasks)
        p = len(self.tasks)
        self._jac = jac.reshape(p, 3, kin.nv)
        self._err = err.reshape(p, 3)
        self._mask = np.array([kin.support_mask(t.frame) for t in self.tasks], dtype=float)[:, None, :]
        self._mask2 = np.ascontiguousarray(self._mask[:, 0, :])
        self._rot_views = [kin.rotation(t.frame) for t in self.tasks]
        self._table = kin.frame_rotations()  # every frame's rotation, one live view (None: one view each)
        self._frames = np.array([t.frame for t in self.tasks], dtype=np.intp) if frames is None else frames
        self._joint_jac = kin.joint_jacobian()
        self._angular = self._joint_jac[3:]
        self._targets: list[Vec] = []
        self._target = np.empty((p, 3, 3))
        self._singular = np.zeros(p, dtype=np.bool_)

    def load_targets(self) -> None:
        """Keep the tasks' targets (once per solve)."""
        if self._table is not None:  # copied into one array (a rotation near π reads its task's own, as pinocchio)
            np.concatenate([t.target for t in self.tasks], out=self._target.reshape(-1, 3))
        else:
            self._targets = [np.asarray(t.target, dtype=float) for t in self.tasks]

    def compute(self) -> None:
        """Jacobian rows and residuals at the current placements: compiled (the rotation log as
        ``pinocchio.log3``'s formula; a task of frame id −1 skipped), ``pinocchio.log3`` itself for a relative
        rotation near π."""
        if self._table is not None:
            if _orientation_rows(self._table, self._frames, self._target, self._joint_jac, self._mask2, self._jac,
                                 self._err, self._singular):
                for s in np.flatnonzero(self._singular).tolist():
                    rot = self._rot_views[s]
                    self._err[s] = rot @ pin.log3(rot.T @ np.asarray(self.tasks[s].target, dtype=float))
            return
        np.multiply(self._angular[None], self._mask, out=self._jac)
        for k, rot in enumerate(self._rot_views):
            self._err[k] = rot @ pin.log3(rot.T @ self._targets[k])


_EPS = float(np.finfo(np.float64).eps)
_PREC = float(_EPS ** (1.0 / 3.0))
"""pinocchio's TaylorSeriesExpansion<double>::precision<2>(): ε^(1/3)."""


@njit(cache=True)
def _log3(r: Vec, out: Vec) -> bool:  # pragma: no cover - compiled
    """``pinocchio.log3(r)`` into ``out`` (pinocchio 4's log3_impl: renormalised, the Taylor expansions at 0);
    False, ``out`` unset, where the angle is near π (pinocchio's singular branch, left to pinocchio)."""
    n0 = np.sqrt(r[0, 0] * r[0, 0] + r[1, 0] * r[1, 0] + r[2, 0] * r[2, 0])
    n1 = np.sqrt(r[0, 1] * r[0, 1] + r[1, 1] * r[1, 1] + r[2, 1] * r[2, 1])
    a0, a1, a2 = r[0, 0] / n0, r[1, 0] / n0, r[2, 0] / n0
    b0, b1, b2 = r[0, 1] / n1, r[1, 1] / n1, r[2, 1] / n1
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0  # col 2 = col 0 × col 1
    a0, a1, a2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0  # col 0 = col 1 × col 2
    tr = a0 + b1 + c2
    cos_value = (tr - 1.0) / 2.0
    if not cos_value >= -1.0 + _PREC:
        return False
    acos_expansion = np.sqrt(2.0 * (1.0 - cos_value) + _EPS * _EPS)
    theta = np.arccos(cos_value) if tr <= 3.0 - _PREC else acos_expansion
    s0, s1, s2 = (b2 - c1) / 2.0, (c0 - a2) / 2.0, (a1 - b0) / 2.0  # unSkew: R(2,1) − R(1,2) etc.
    sq = s0 * s0 + s1 * s1 + s2 * s2
    t = theta / np.sin(theta) if theta >= _PREC else 1.0 + sq / 6.0 + sq * sq * 3.0 / 40.0
    out[0], out[1], out[2] = t * s0, t * s1, t * s2
    return True


@njit(cache=True)
def _orientation_rows(table: Vec, frames: NDArray[np.intp], target: Vec, j: Vec, mask: Vec, jac: Vec, err: Vec,
                      singular: NDArray[np.bool_]) -> bool:  # pragma: no cover - compiled
    """:meth:`OrientationRows.compute`'s rows (``ω`` masked: bit for bit) and residuals ``R log(Rᵀ R̄)``; True if a
    residual is left to pinocchio (``singular``); a task of frame id −1 left as it was (not singular)."""
    nv = j.shape[1]
    rel = np.empty((3, 3))
    log = np.empty(3)
    left = False
    for k in range(frames.shape[0]):
        f = frames[k]
        if f < 0:
            singular[k] = False
            continue
        for ax in range(3):
            for v in range(nv):
                jac[k, ax, v] = j[ax + 3, v] * mask[k, v]
        for a in range(3):
            for b in range(3):
                rel[a, b] = table[f, 0, a] * target[k, 0, b] + table[f, 1, a] * target[k, 1, b] + \
                    table[f, 2, a] * target[k, 2, b]
        singular[k] = not _log3(rel, log)
        if singular[k]:
            left = True
            continue
        for a in range(3):
            err[k, a] = table[f, a, 0] * log[0] + table[f, a, 1] * log[1] + table[f, a, 2] * log[2]
    return left


@njit(cache=True)
def soft_weights(weights: Vec, hard: NDArray[np.bool_], sw: Vec, bounds: NDArray[np.intp], frames: NDArray[np.intp],
                 live: NDArray[np.intp], skip: bool) -> None:  # pragma: no cover - compiled
    """A solve's row weights and live frames: ``sw`` (M,) ``√weights`` on the soft rows, 0 on the ``hard`` ones (as
    ``np.sqrt(weights) * ~hard``); ``live`` (T,) each stacked task's ``frames`` id (−1: not a frame task; task ``k``'s
    rows ``bounds[k]:bounds[k + 1]``), −1 also where ``skip`` and the task is soft with weight 0 in each row."""
    for r in range(weights.shape[0]):
        sw[r] = np.sqrt(weights[r]) * (0.0 if hard[r] else 1.0)
    for k in range(frames.shape[0]):
        idle = skip
        if skip:
            for r in range(bounds[k], bounds[k + 1]):
                if sw[r] != 0.0 or hard[r]:
                    idle = False
                    break
        live[k] = -1 if idle else frames[k]
