"""IK constraints: boxes on the joint angles and floor points that must stay at or above z = 0.

* :class:`JointBounds`: the robot's joint position limits, ``lower ≤ q_j ≤ upper``;
* :class:`VelocityBounds`: ``|q_j − reference_j| ≤ limit · dt`` (one step's joint velocity bound);
* :class:`AccelerationBounds`: ``|q_j − prediction_j| ≤ limit · dt²`` around the constant-velocity prediction
  (one step's joint acceleration bound), its centre clipped into the joint limits so that it always meets them;
* :class:`FloorPoints`: points fixed in a frame (e.g. the sole corners) at ``z ≥ 0``, inequalities the
  solver keeps with an active set on the predicted heights; with ``raise_base`` the floating base is lifted
  after the solve by whatever a point is still below the floor (joint bounds can leave one there).

Boxes are on the joint angles (the floating base is unbounded); the solver intersects every box given.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError
from pipeline.robot.ik.tasks import Kinematics, Task
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


class JointBounds:
    """The robot's joint position limits."""

    def __init__(self, robot: Robot) -> None:
        self.lower = np.asarray(robot.lower, dtype=float)
        self.upper = np.asarray(robot.upper, dtype=float)

    def box(self) -> tuple[Vec, Vec]:
        """(n,) lower and upper joint angles [rad]."""
        return self.lower, self.upper


class VelocityBounds:
    """Joint angles within ``limit · dt`` of ``reference`` (nq; set it, and ``dt``, before each solve);
    ``limit`` [rad/s] is one value for every joint or one per joint (n,)."""

    def __init__(self, robot: Robot, limit: float | ArrayLike, dt: float = 1.0) -> None:
        values = np.asarray(limit, dtype=float)
        if values.shape not in ((), (robot.n,)) or not np.all(values > 0):
            raise InputError(f"VelocityBounds: limit = {values.tolist()} rad/s must be > 0, one value or one per joint "
                             f"({robot.n})")
        self.limit: float | Vec = float(values) if values.shape == () else values
        self.dt = float(dt)
        self.reference = np.array(pin.neutral(robot.model), dtype=float)

    def box(self) -> tuple[Vec, Vec]:
        """(n,) lower and upper joint angles [rad] this step may reach."""
        bound = self.limit * self.dt
        return self.reference[7:] - bound, self.reference[7:] + bound


class AccelerationBounds:
    """Joint angles within ``limit · dt²`` of the constant-velocity prediction ``prediction`` (nq; set it and ``dt``
    before each solve, :func:`pipeline.robot.ik.tasks.predict`); ``limit`` [rad/s²] is one value for every joint or
    one per joint (n,). ``active = False`` (e.g. before two frames exist) makes the box unbounded.

    The box's centre is the prediction clipped into the joint position limits: a prediction past a limit would
    otherwise give a box that misses them. The box also brakes ahead of a limit: moving towards it, the velocity
    after this step is at most the one that stops at the limit at ``limit`` deceleration (``v² = 2 a d`` with
    ``d`` the distance left after the step), as far as the box allows. Set ``previous`` (nq, the frame before)
    with ``prediction``."""

    def __init__(self, robot: Robot, limit: float | ArrayLike, dt: float = 1.0) -> None:
        values = np.asarray(limit, dtype=float)
        if values.shape not in ((), (robot.n,)) or not np.all(values > 0):
            raise InputError(f"AccelerationBounds: limit = {values.tolist()} rad/s² must be > 0, one value or one per "
                             f"joint ({robot.n})")
        self.limit: float | Vec = float(values) if values.shape == () else values
        self.dt = float(dt)
        self.active = False
        self.prediction = np.array(pin.neutral(robot.model), dtype=float)
        self.previous = np.array(pin.neutral(robot.model), dtype=float)
        self._lower = np.asarray(robot.lower, dtype=float)
        self._upper = np.asarray(robot.upper, dtype=float)

    def box(self) -> tuple[Vec, Vec]:
        """(n,) lower and upper joint angles [rad] this step may reach (infinite while not ``active``)."""
        if not self.active:
            inf = np.full(self._lower.shape, np.inf)
            return -inf, inf
        centre = np.clip(self.prediction[7:], self._lower, self._upper)
        a, dt = self.limit, self.dt
        bound = a * dt * dt
        prev = self.previous[7:]
        # v = −a dt + √(a² dt² + 2 a d): the speed after the step that still stops within d = limit − q_prev − v dt
        up = -a * dt + np.sqrt(a * a * dt * dt + 2 * a * np.maximum(self._upper - prev, 0.0))
        down = -a * dt + np.sqrt(a * a * dt * dt + 2 * a * np.maximum(prev - self._lower, 0.0))
        lo = np.minimum(np.maximum(centre - bound, prev - down * dt), centre + bound)
        hi = np.maximum(np.minimum(centre + bound, prev + up * dt), centre - bound)
        return lo, hi


class FloorPoints:
    """Points ``offsets`` (C, 3) [m] in the axes of frame ``frame`` (its origin moved by them) held at z ≥ 0.

    While ``unless`` (a task) is hard, its rows already hold the frame (e.g. a sole locked flat on the
    ground) and these inequalities are left out of the step.
    """

    def __init__(self, frame: int, offsets: ArrayLike, unless: Task | None = None, raise_base: bool = True) -> None:
        self.frame = frame
        self.offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
        self.unless = unless
        self.raise_base = raise_base
        self._kin: Kinematics | None = None
        self._cached: tuple[Vec, Vec, Vec] = (np.zeros(3), np.eye(3), np.zeros(0))

    @property
    def active(self) -> bool:
        return self.unless is None or not self.unless.hard

    def _views(self, kin: Kinematics) -> tuple[Vec, Vec, Vec]:
        """Live views of the frame's position and rotation in ``kin``'s data, and its support mask (as float)."""
        if self._kin is not kin:
            self._kin = kin
            self._cached = (kin.translation(self.frame), kin.rotation(self.frame),
                            kin.support_mask(self.frame).astype(float))
        return self._cached

    def rows(self, kin: Kinematics) -> tuple[Vec, Vec]:
        """(C, nv) height rows ``∂z/∂v`` and (C,) heights [m] of the points; placements must be current.

        The frame's LOCAL_WORLD_ALIGNED Jacobian rows are formed from ``kin``'s joint Jacobian as
        :mod:`pipeline.robot.ik.frame_rows` does (the same numbers as ``pinocchio.getFrameJacobian``)."""
        rows, z = np.empty((len(self.offsets), kin.nv)), np.empty(len(self.offsets))
        self.rows_into(kin, rows, z)
        return rows, z

    def rows_into(self, kin: Kinematics, rows: Vec, z: Vec) -> None:
        """:meth:`rows` written into ``rows`` (C, nv) and ``z`` (C,): the offsets turned into world axes by one
        product, the rest compiled (:func:`_floor_rows`, numpy's element-wise operations in their order)."""
        pos, rot, mask = self._views(kin)
        _floor_rows(kin.joint_jacobian(), pos, self.offsets @ rot.T, mask, rows, z)

    def lowest(self, kin: Kinematics, q: Vec | None = None) -> float:
        """[m] height of the lowest point at ``q`` (None: at the current placements)."""
        if q is not None:
            pin.framesForwardKinematics(kin.model, kin.data, q)
        pos, rot, _ = self._cached if self._kin is kin else self._views(kin)
        return float(pos[2]) + min((self.offsets @ rot.T)[:, 2].tolist())  # = the min of the heights, to the bit


@njit(cache=True)
def _floor_rows(j: Vec, pos: Vec, r: Vec, mask: Vec, rows: Vec, z: Vec) -> None:  # pragma: no cover - compiled
    """Rows ``z of (v_O − p × ω + ω × r)`` masked to the frame's support and heights ``p_z + r_z`` of the points at
    world offsets ``r`` (C, 3) from the frame's position ``pos``: numpy's ``(j[2] − (p_x j[4] − p_y j[3])) mask +
    r_y (j[3] mask) − r_x (j[4] mask)``, element by element in the same order (bit for bit)."""
    nv = j.shape[1]
    for c in range(r.shape[0]):
        z[c] = pos[2] + r[c, 2]
        for v in range(nv):
            m = mask[v]
            lin_z = (j[2, v] - (pos[0] * j[4, v] - pos[1] * j[3, v])) * m
            rows[c, v] = lin_z + r[c, 1] * (j[3, v] * m) - r[c, 0] * (j[4, v] * m)


@njit(cache=True)
def intersect_box(lo_q: Vec, hi_q: Vec, lo_c: Vec, hi_c: Vec) -> None:  # pragma: no cover - compiled
    """``[lo_q, hi_q]`` ∩ ``[lo_c, hi_c]`` in place, per joint; where they miss, both ends pin to the nearest edge of
    ``[lo_q, hi_q]`` (``hi_q`` if ``lo_c`` is above it, else ``lo_q``). np.maximum / np.minimum's choices (nan
    propagates, the first of equal values)."""
    for i in range(lo_q.shape[0]):
        a, b, c, d = lo_q[i], hi_q[i], lo_c[i], hi_c[i]
        lo = a if (a >= c or a != a) else c
        hi = b if (b <= d or b != b) else d
        if lo > hi:
            lo = hi = b if c > b else a
        lo_q[i], hi_q[i] = lo, hi
