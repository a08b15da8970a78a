"""IK tasks: each is a residual r(q) (target ⊖ current) and its Jacobian J, with r(q ⊕ δ) ≈ r(q) − J δ.

A task is *soft* (its rows enter the cost ``weight · ‖r − J dq‖²``) or *hard* (its rows are the equality
``J dq = r`` of the step; ``softening`` regularises that row in the KKT system, so conflicting hard rows give
way in proportion to it instead of making the system singular). :func:`pipeline.robot.ik.solver.solve`
stacks the tasks' rows into preallocated arrays; each task writes its own rows with :meth:`Task.compute`.

Frame and CoM Jacobians are Pinocchio's LOCAL_WORLD_ALIGNED ones over the velocity ``v`` (nv); an
orientation residual is the world-frame rotation vector ``R log(Rᵀ R̄)`` and its Jacobian the angular rows
(the Gauss–Newton approximation: exact at zero error). Regularisation tasks (:class:`Posture`,
:class:`Smoothness`, :class:`Damping`) have the identity as Jacobian (``diagonal``): the solver adds them to
the normal equations' diagonal instead of stacking nv rows.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]
LWA = pin.LOCAL_WORLD_ALIGNED


class Kinematics:
    """One robot and a Pinocchio data of its own; :meth:`update` computes placements and joint Jacobians."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = int(robot.nv)
        self._placements: dict[int, pin.SE3] = {}  # frame -> data.oMf[frame], whose memory the views share
        self._table: tuple[Vec | None] | None = None  # (frame_translations(),) once it is made
        self._rotations: tuple[Vec | None] | None = None  # (frame_rotations(),) once it is made

    def update(self, q: Vec) -> None:
        """Joint Jacobians and frame placements at ``q`` (what every task's :meth:`Task.compute` reads)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def frame_jacobian(self, frame: int) -> Vec:
        """(6, nv) LOCAL_WORLD_ALIGNED Jacobian of frame ``frame`` (linear rows first); needs :meth:`update`."""
        jac: Vec = pin.getFrameJacobian(self.model, self.data, frame, LWA)
        return jac

    def joint_jacobian(self) -> Vec:
        """(6, nv) live view of ``data.J`` (every joint's world Jacobian at the origin, ``[v_O; ω]``), as of the
        last :meth:`update`."""
        jac: Vec = self.data.J
        return jac

    def _placement(self, frame: int) -> pin.SE3:
        if frame not in self._placements:
            self._placements[frame] = self.data.oMf[frame]
        return self._placements[frame]

    def translation(self, frame: int) -> Vec:
        """(3,) live view of frame ``frame``'s world position (``data.oMf``), as of the last :meth:`update`."""
        view: Vec = self._placement(frame).translation
        return view

    def rotation(self, frame: int) -> Vec:
        """(3, 3) live view of frame ``frame``'s world rotation, as of the last :meth:`update`."""
        view: Vec = self._placement(frame).rotation
        return view

    def frame_translations(self) -> Vec | None:
        """(nframes, 3) read-only live view of every frame's world position, or None.

        Pinocchio keeps ``data.oMf`` in one contiguous vector of SE3 (rotation then translation); where the
        addresses show that layout, one strided view covers all of it, so a group of positions is one ``take``
        instead of one Python call per frame. Checked against each frame's own view; None where it does not hold."""
        if self._table is None:
            self._table = (self._strided_translations(),)
        return self._table[0]

    def frame_rotations(self) -> Vec | None:
        """(nframes, 3, 3) read-only live view of every frame's world rotation, or None: as
        :meth:`frame_translations`, over the rotation part of each SE3 (checked against each frame's own view)."""
        if self._rotations is None:
            self._rotations = (self._strided_rotations(),)
        return self._rotations[0]

    def _strided_rotations(self) -> Vec | None:
        n = int(self.model.nframes)
        views = [self.rotation(f) for f in range(n)]
        addresses = np.array([v.__array_interface__["data"][0] for v in views], dtype=np.int64)
        stride = int(addresses[1] - addresses[0]) if n > 1 else 0
        if n < 2 or stride <= 0 or np.any(np.diff(addresses) != stride):
            return None
        inner = views[0].strides
        table: Vec = np.lib.stride_tricks.as_strided(views[0], shape=(n, 3, 3), strides=(stride, *inner),
                                                     writeable=False)
        if not all(np.shares_memory(table[f], views[f]) and np.array_equal(table[f], views[f]) for f in range(n)):
            return None
        return table

    def _strided_translations(self) -> Vec | None:
        n = int(self.model.nframes)
        views = [self.translation(f) for f in range(n)]
        addresses = np.array([v.__array_interface__["data"][0] for v in views], dtype=np.int64)
        stride = int(addresses[1] - addresses[0]) if n > 1 else 0
        if n < 2 or stride <= 0 or np.any(np.diff(addresses) != stride) or views[0].strides != (8,):
            return None
        table: Vec = np.lib.stride_tricks.as_strided(views[0], shape=(n, 3), strides=(stride, 8), writeable=False)
        if not all(np.shares_memory(table[f], views[f]) and np.array_equal(table[f], views[f]) for f in range(n)):
            return None
        return table

    def support_mask(self, frame: int) -> NDArray[np.bool_]:
        """(nv,) the velocity variables of the joints that move frame ``frame`` (its Jacobian's nonzero columns)."""
        mask = np.zeros(self.nv, dtype=bool)
        for joint in self.model.supports[self.model.frames[frame].parentJoint]:
            start = self.model.idx_vs[joint]
            mask[start:start + self.model.nvs[joint]] = True
        return mask


_SOFTENINGS_SET = [0]  # how many times any task's softening was set


def softenings_set() -> int:
    """How many times any task's ``softening`` has been set: a solver keeps what it derived from the softenings
    while this stays the same."""
    return _SOFTENINGS_SET[0]


_WEIGHTS_SET = [0]  # how many times any task's weight was set, filled or shared (not written through a view)


def weights_set() -> int:
    """How many times any task's ``weight`` has been set (:attr:`Task.weight`, :meth:`Task.fill_weight`,
    :meth:`Task.share_weight`): a solver keeps what it derived from the weights' arrays, and from the diagonal
    tasks' values, while this stays the same (a stacked task's weights written through a solver's array,
    :meth:`pipeline.robot.ik.solver.IKProblem.stacked_weights`, do not count: the solver reads those each solve)."""
    return _WEIGHTS_SET[0]


class Task:
    """A residual of ``dim`` rows; soft with ``weight`` (scalar or per row) or hard (an equality)."""

    diagonal = False
    """True: the Jacobian is the identity (nv rows); :meth:`compute` writes only the residual."""

    def __init__(self, dim: int, *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = True) -> None:
        self.dim = int(dim)
        self._weight: Vec = np.zeros(self.dim)
        self.weight = weight
        self.hard = hard
        self.softening = softening
        self.converge = converge
        """Counts in the solve's stopping test (``IKConfig.tolerance``)."""

    @property
    def weight(self) -> Vec:
        """(dim,) cost weight of each row (used while the task is soft); the task's own array: set, don't edit."""
        return self._weight

    @weight.setter
    def weight(self, value: float | ArrayLike) -> None:
        _WEIGHTS_SET[0] += 1
        if isinstance(value, float | int | np.floating):  # the per-frame case: no array checks
            if not 0.0 <= value < math.inf:
                raise InputError(f"{type(self).__name__}: weight = {value} must be finite and >= 0")
            self._weight.fill(value)  # in place: the per-frame case, without allocations
            return
        w = np.array(np.broadcast_to(np.asarray(value, dtype=float), (self.dim,)))
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise InputError(f"{type(self).__name__}: weights must be finite and >= 0, got {value!r}")
        self._weight = w

    def fill_weight(self, value: float) -> None:
        """Every row's weight to ``value`` in place, unchecked: for a caller that checked it to be finite and
        >= 0 (:meth:`pipeline.robot.ik.frame_ik.FrameIK.solve` checks a frame's weights at once)."""
        _WEIGHTS_SET[0] += 1
        self._weight.fill(value)

    def share_weight(self, view: Vec) -> None:
        """Keep the row weights in ``view`` (dim,) from now on, their values copied in: a solver's array of every
        task's weights (:class:`pipeline.robot.ik.solver.IKProblem`), read at once. A scalar weight set later and
        :meth:`fill_weight` write into it; an array weight set later gives the task an array of its own again (the
        solver sees ``weight is not view`` and shares it anew)."""
        view[:] = self.weight
        self._weight = view
        _WEIGHTS_SET[0] += 1

    @property
    def softening(self) -> Vec:
        """(dim,) KKT regularisation of each row while the task is hard (smaller: gives way later)."""
        return self._softening

    @softening.setter
    def softening(self, value: float | ArrayLike) -> None:
        self._softening = np.broadcast_to(np.asarray(value, dtype=float), (self.dim,))
        _SOFTENINGS_SET[0] += 1

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        """Write the (dim, nv) Jacobian into ``jac`` and the (dim,) residual into ``err`` at ``q``."""
        raise NotImplementedError


def _target(name: str, value: ArrayLike, shape: tuple[int, ...]) -> Vec:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: target must be finite with shape {shape}, got shape {arr.shape}")
    return arr


class FramePosition(Task):
    """World position (3) of a frame."""

    def __init__(self, frame: int, target: ArrayLike = (0.0, 0.0, 0.0),
                 *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = True) -> None:
        super().__init__(3, weight=weight, hard=hard, softening=softening, converge=converge)
        self.frame = frame
        self.target = _target("FramePosition", target, (3,))

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        jac[:] = pin.getFrameJacobian(kin.model, kin.data, self.frame, LWA)[:3]
        err[:] = self.target - kin.data.oMf[self.frame].translation


class FrameOrientation(Task):
    """World orientation (3) of a frame: residual ``R log(Rᵀ R̄)`` for the target ``R̄``."""

    def __init__(self, frame: int, target: ArrayLike | None = None,
                 *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = True) -> None:
        super().__init__(3, weight=weight, hard=hard, softening=softening, converge=converge)
        self.frame = frame
        self.target = _target("FrameOrientation", np.eye(3) if target is None else target, (3, 3))

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        rot = kin.data.oMf[self.frame].rotation
        jac[:] = pin.getFrameJacobian(kin.model, kin.data, self.frame, LWA)[3:]
        err[:] = rot @ pin.log3(rot.T @ self.target)


class FramePose(Task):
    """World placement (6): position rows, then orientation rows as :class:`FrameOrientation`."""

    def __init__(self, frame: int, target: pin.SE3 | None = None,
                 *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = True) -> None:
        super().__init__(6, weight=weight, hard=hard, softening=softening, converge=converge)
        self.frame = frame
        self.target = pin.SE3.Identity() if target is None else target

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        now = kin.data.oMf[self.frame]
        jac[:] = pin.getFrameJacobian(kin.model, kin.data, self.frame, LWA)
        err[:3] = self.target.translation - now.translation
        err[3:] = now.rotation @ pin.log3(now.rotation.T @ self.target.rotation)


class Com(Task):
    """Centre of mass position, the world ``axes`` of it (e.g. (0, 1): horizontal only)."""

    def __init__(self, target: ArrayLike, axes: tuple[int, ...] = (0, 1, 2),
                 *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = True) -> None:
        super().__init__(len(axes), weight=weight, hard=hard, softening=softening, converge=converge)
        self.axes = list(axes)
        self.target = _target("Com", target, (len(axes),))

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        com = np.asarray(pin.centerOfMass(kin.model, kin.data, q))
        jac[:] = np.asarray(pin.jacobianCenterOfMass(kin.model, kin.data, q, False))[self.axes]
        err[:] = self.target - com[self.axes]


class Posture(Task):
    """Pull towards the configuration ``reference`` (nq): residual ``−(q ⊖ reference)``, per-variable weights."""

    diagonal = True

    def __init__(self, robot: Robot, reference: ArrayLike, *, weight: float | ArrayLike = 1.0, hard: bool = False,
                 softening: float | ArrayLike = 1e-8, converge: bool = False) -> None:
        super().__init__(int(robot.nv), weight=weight, hard=hard, softening=softening, converge=converge)
        self.reference = _target(type(self).__name__, reference, (int(robot.nq),))

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        np.negative(pin.difference(kin.model, self.reference, q), out=err)


class Smoothness(Posture):
    """Pull towards the previous solution (set ``reference`` to it before each solve)."""


class Acceleration(Posture):
    """Pull towards the constant-velocity prediction ``q_pred = q[t−1] ⊕ (q[t−1] ⊖ q[t−2])`` (set ``reference``
    to it before each solve, e.g. with :func:`predict`): the residual is the step's change of velocity times dt,
    so its weight penalises joint (and base) acceleration, ``‖a‖² dt⁴``."""


def predict(robot: Robot, q_prev: ArrayLike, q_before: ArrayLike) -> Vec:
    """(nq,) the constant-velocity prediction ``q_prev ⊕ (q_prev ⊖ q_before)`` of the next configuration."""
    step = pin.difference(robot.model, np.asarray(q_before, dtype=float), np.asarray(q_prev, dtype=float))
    predicted: Vec = pin.integrate(robot.model, np.asarray(q_prev, dtype=float), step)
    return predicted


class Damping(Task):
    """Levenberg–Marquardt damping: residual 0, so it only shortens the step (never biases the solution)."""

    diagonal = True

    def __init__(self, robot: Robot, weight: float | ArrayLike = 1e-6) -> None:
        super().__init__(int(robot.nv), weight=weight, converge=False)

    def compute(self, kin: Kinematics, q: Vec, jac: Vec, err: Vec) -> None:
        err[:] = 0.0
