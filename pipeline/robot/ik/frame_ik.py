"""Frame-by-frame retargeting IK: weighted keypoint and orientation tasks, hard joint bounds.

Each frame solves, by a few Gauss–Newton steps of :func:`pipeline.robot.ik.solver.solve` warm-started at
the previous frame,

    min_q  Σ_k w_k ‖p_k(q) − t_k‖² + Σ_o w_o ‖log(R_o(q)ᵀ R̄_o)‖² + λ_s ‖q ⊖ q_prev‖² + λ_a ‖q ⊖ q_pred‖²
           + λ_p ‖q ⊖ q_nom‖²
    s.t.   lower ≤ q_joints ≤ upper,   |q_joints − q_prev,joints| ≤ v_max · dt,   z(c) ≥ 0 for every floor corner c,
           |q_joints − q_pred,joints| ≤ a_max · dt²   (optional)

with one :class:`~.tasks.FramePosition` per point frame, one :class:`~.tasks.FrameOrientation` per orientation
frame, :class:`~.tasks.Smoothness`, :class:`~.tasks.Posture` and :class:`~.tasks.Damping`. With the frame before
``q_prev`` given (``q_before``), ``q_pred = q_prev ⊕ (q_prev ⊖ q_before)`` is the constant-velocity prediction:
λ_a > 0 adds :class:`~.tasks.Acceleration` (a pull towards it) and a_max > 0 :class:`~.constraints.AccelerationBounds`
(a box around it); both are off for a frame without ``q_before``. A point or
orientation marked hard for a frame (e.g. a sole in stance) is an equality of the step instead of a weighted
term; heights (z of points) give way last when hard rows conflict.

Floor corners (e.g. the sole corners) are hard too (:class:`~.constraints.FloorPoints`): a corner the step
would take below the floor is held on it and the step solved again; where the joint bounds leave one below
it anyway, the floating base is raised by the difference, so no corner ends a frame below z = 0. Corners of
a point held hard are left out (its rows already hold it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import ArrayLike, NDArray

from pipeline.robot.ik.constraints import AccelerationBounds, FloorPoints, JointBounds, VelocityBounds
from pipeline.robot.ik.held_search import REFUSED, SHRUNK
from pipeline.robot.ik.solver import Constraint, IKConfig, IKProblem
from pipeline.robot.ik.tasks import (
    Acceleration,
    Damping,
    FrameOrientation,
    FramePosition,
    Kinematics,
    Posture,
    Smoothness,
    Task,
    predict,
)
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]
POINT_SOFTENING = (1e-8, 1e-8, 1e-12)
"""KKT softening of a hard point's x, y, z rows: heights give way last."""


@dataclass(frozen=True)
class FrameIKConfig:
    """Options of the retargeting problem (:class:`FrameIK`)."""

    iterations: int = 2
    """Gauss–Newton steps per frame (after the first frame, which gets ``first_iterations``)."""
    first_iterations: int = 40
    """Gauss–Newton steps for a first frame, far from any previous solution (riley passes it as ``iterations``)."""
    smoothness: float = 1e-3
    """λ_s: weight of the change from the previous frame's solution."""
    posture: float = 1e-5
    """λ_p: weight of the distance to the nominal posture (keeps the null space tame)."""
    damping: float = 1e-6
    """Levenberg–Marquardt damping added to the normal equations."""
    velocity_limit: float | tuple[float, ...] = 5.0
    """[rad/s] joint velocity bound: one for every joint, or one per joint (the robot's joint order)."""
    acceleration: float = 0.0
    """λ_a: weight of the change from the constant-velocity prediction (0: no such term)."""
    acceleration_limit: float | tuple[float, ...] = 0.0
    """[rad/s²] joint acceleration bound around the prediction, one or one per joint (0: none)."""
    release_bounds: bool = True
    """Solve each step's box with :func:`pipeline.robot.ik.solver.box_solve`'s ``release`` (where the step has
    equality rows: a sole held in stance, a floor corner): without it, a step that overshoots the velocity box far
    can break the stance equalities and the next frame swings back (every joint flipping between ± its velocity
    bound; the squat clip needed a time scale of 6.6 for it, 1.0 with it)."""
    compiled: bool = True
    """Each step's linear algebra compiled (:attr:`pipeline.robot.ik.solver.IKConfig.compiled`); False: the numpy
    reference."""
    active_set: str = "passes"
    """Each step's box: "passes" or "exact" (:attr:`pipeline.robot.ik.solver.IKConfig.active_set`; "exact" keeps the
    held soles, relaxing the velocity bound first; :meth:`FrameIK.relaxed` counts the relaxed steps)."""
    held_line_search: int = 0
    """Halvings of a step whose pose holds the held soles (the hard rows) worse than the pose it left
    (:attr:`pipeline.robot.ik.solver.IKConfig.held_line_search`; :meth:`FrameIK.held_counts` counts them); 0: off."""


@dataclass(frozen=True)
class FrameTargets:
    """One frame's targets for :meth:`FrameIK.solve`."""

    points: ArrayLike
    """(P, 3) [m] world targets of the point frames."""
    point_weights: ArrayLike
    """(P,) their weights (0: ignored this frame)."""
    rotations: ArrayLike
    """(O, 3, 3) world target rotations of the orientation frames."""
    rotation_weights: ArrayLike
    """(O,) their weights."""
    hard_points: ArrayLike | None = None
    """(P,) bool: points held as equalities this frame instead of weighted (None: none)."""
    hard_rotations: ArrayLike | None = None
    """(O,) bool: orientations held as equalities this frame (None: none)."""


class FrameIK:
    """IK over a fixed set of point frames and orientation frames of one robot; see the module docstring."""

    def __init__(self, robot: Robot, point_frames: Sequence[str], orientation_frames: Sequence[str],
                 nominal: ArrayLike, config: FrameIKConfig | None = None) -> None:
        self.robot = robot
        self.config = config or FrameIKConfig()
        c = self.config
        self.kin = Kinematics(robot)
        self.points = [FramePosition(robot.frame_id(f), softening=POINT_SOFTENING) for f in point_frames]
        self.orientations = [FrameOrientation(robot.frame_id(f)) for f in orientation_frames]
        self.smoothness = Smoothness(robot, pin.neutral(robot.model), weight=c.smoothness)
        self.posture = Posture(robot, nominal, weight=np.full(robot.nv, c.posture))
        self._accel_weight = np.full(robot.nv, c.acceleration)
        self.acceleration = Acceleration(robot, pin.neutral(robot.model), weight=self._accel_weight)
        self.tasks: list[Task] = [*self.points, *self.orientations, self.smoothness, self.posture,
                                  Damping(robot, c.damping)]
        if self._accel_weight.any():  # only when asked: a zero-weight pull still costs its residual per step
            self.tasks.insert(-1, self.acceleration)
        self.velocity = VelocityBounds(robot, c.velocity_limit)
        limited = np.any(np.asarray(c.acceleration_limit, dtype=float) > 0)
        self.accel_bounds = AccelerationBounds(robot, c.acceleration_limit) if limited else None
        self._predicting = bool(self._accel_weight.any()) or self.accel_bounds is not None
        self.constraints: list[Constraint] = [JointBounds(robot), self.velocity, *self._accel_boxes()]
        self.floors: list[FloorPoints] = []
        self.problem = IKProblem(self.kin, self.tasks, self.constraints)
        self._point_views: list[Vec] | None = None
        self._tables: tuple[Vec | None, Vec | None] = (None, None)
        self._frame_ids: tuple[NDArray[np.intp], NDArray[np.intp]] = (np.zeros(0, np.intp), np.zeros(0, np.intp))
        self._rotation_views: list[Vec] = []
        self._configs: dict[int, IKConfig] = {}
        self._rows_of: IKProblem | None = None  # the problem _rows_ok was checked against
        self._rows_ok = False

    def set_floor_corners(self, corners: Sequence[tuple[int, Vec]]) -> None:
        """Hard floor points: ``(k, offsets)`` pairs, ``offsets`` (C, 3) [m] in the frame of point frame ``k``
        (e.g. the four sole corners). Every solve keeps each of them at z ≥ 0 (see the module docstring)."""
        self.floors = [FloorPoints(self.points[int(k)].frame, o, unless=self.points[int(k)]) for k, o in corners]
        self.constraints = [JointBounds(self.robot), self.velocity, *self._accel_boxes(), *self.floors]
        self.problem = IKProblem(self.kin, self.tasks, self.constraints)

    def _accel_boxes(self) -> list[Constraint]:
        return [] if self.accel_bounds is None else [self.accel_bounds]

    def set_posture_weights(self, weights: dict[str, float]) -> None:
        """Per-joint weights of the nominal-posture term (joint name -> λ_p)."""
        w = np.array(self.posture.weight)
        for name, value in weights.items():
            w[6 + self.robot.joint_names.index(name)] = value
        self.posture.weight = w

    def placements(self, q: Vec) -> tuple[Vec, Vec]:
        """World positions (P, 3) of the point frames and rotations (O, 3, 3) of the orientation frames."""
        kin = self.kin
        pin.framesForwardKinematics(kin.model, kin.data, q)
        if self._point_views is None:  # live views of the placements, made once
            self._point_views = [kin.translation(t.frame) for t in self.points]
            self._rotation_views = [kin.rotation(t.frame) for t in self.orientations]
            self._tables = (kin.frame_translations(), kin.frame_rotations())
            self._frame_ids = (np.array([t.frame for t in self.points], dtype=np.intp),
                               np.array([t.frame for t in self.orientations], dtype=np.intp))
        table_t, table_r = self._tables
        if table_t is not None and table_r is not None:  # one gather each (copies: the same numbers)
            return table_t[self._frame_ids[0]], table_r[self._frame_ids[1]]
        pos = np.array(self._point_views).reshape(-1, 3)
        rot = np.array(self._rotation_views).reshape(-1, 3, 3)
        return pos, rot

    def solve(self, q: Vec, targets: FrameTargets, q_prev: Vec, dt: float, iterations: int | None = None,
              q_before: Vec | None = None) -> Vec:
        """One frame: start at ``q`` (nq), reach ``targets`` within the velocity bound from ``q_prev`` over
        ``dt`` [s]; ``iterations`` Gauss–Newton steps (default ``config.iterations``). ``q_before``, the frame
        before ``q_prev`` (``dt`` earlier), turns on the acceleration term and bound (module docstring)."""
        n_iter = self.config.iterations if iterations is None else iterations
        points, weights = np.asarray(targets.points, float), np.asarray(targets.point_weights, float)
        rots, rot_weights = np.asarray(targets.rotations, float), np.asarray(targets.rotation_weights, float)
        hard_p = (np.zeros(len(self.points), bool) if targets.hard_points is None
                  else np.asarray(targets.hard_points, bool))
        hard_r = (np.zeros(len(self.orientations), bool) if targets.hard_rotations is None
                  else np.asarray(targets.hard_rotations, bool))
        valid = _valid_weights(weights, rot_weights)  # every weight finite and >= 0
        rows = self._weight_rows() if valid else None
        if rows is not None:  # the problem's rows at once
            p = len(self.points)
            rows[:p] = weights[:, None]
            rows[p:] = rot_weights[:, None]
            for task, point, hard in zip(self.points, points, hard_p.tolist(), strict=True):
                task.target, task.hard = point, hard
            for rtask, rot, hard in zip(self.orientations, rots, hard_r.tolist(), strict=True):
                rtask.target, rtask.hard = rot, hard
        elif valid:  # filled unchecked
            for task, point, weight, hard in zip(self.points, points, weights.tolist(), hard_p.tolist(), strict=True):
                task.target, task.hard = point, hard
                task.fill_weight(weight)
            for rtask, rot, weight, hard in zip(self.orientations, rots, rot_weights.tolist(), hard_r.tolist(),
                                                strict=True):
                rtask.target, rtask.hard = rot, hard
                rtask.fill_weight(weight)
        else:  # each task's setter names the bad one
            for task, point, weight, hard in zip(self.points, points, weights.tolist(), hard_p.tolist(), strict=True):
                task.target, task.hard, task.weight = point, hard, weight
            for rtask, rot, weight, hard in zip(self.orientations, rots, rot_weights.tolist(), hard_r.tolist(),
                                                strict=True):
                rtask.target, rtask.hard, rtask.weight = rot, hard, weight
        self.smoothness.reference = q_prev
        self.velocity.reference, self.velocity.dt = q_prev, dt
        if self._predicting:
            self._predict(q_prev, q_before, dt)
        if n_iter not in self._configs:
            self._configs[n_iter] = IKConfig(iterations=n_iter, release_bounds=self.config.release_bounds,
                                             compiled=self.config.compiled, active_set=self.config.active_set,
                                             held_line_search=self.config.held_line_search)
        return self.problem.solve(q, self._configs[n_iter], residuals=False).q

    def _weight_rows(self) -> Vec | None:
        """(P + O, 3) the point and orientation tasks' row weights in the problem's stacked weights (a view: writing
        sets them), or None where those tasks are not its first stacked ones (tasks replaced after the problem)."""
        problem = self.problem
        if self._rows_of is not problem:
            frame_tasks = [*self.points, *self.orientations]
            stacked = problem.stacked
            self._rows_of = problem
            self._rows_ok = len(stacked) >= len(frame_tasks) and all(
                a is b for a, b in zip(stacked, frame_tasks, strict=False))
        if not self._rows_ok:
            return None
        return problem.stacked_weights()[: 3 * (len(self.points) + len(self.orientations))].reshape(-1, 3)

    def _predict(self, q_prev: Vec, q_before: Vec | None, dt: float) -> None:
        """Point the acceleration term and box at the constant-velocity prediction (off without ``q_before``)."""
        pred = None if q_before is None else predict(self.robot, q_prev, q_before)
        if pred is not None:
            self.acceleration.reference = pred
        self.acceleration.weight = self._accel_weight if pred is not None else 0.0
        if self.accel_bounds is not None:
            self.accel_bounds.active = pred is not None
            if pred is not None:
                self.accel_bounds.prediction, self.accel_bounds.previous, self.accel_bounds.dt = pred, q_prev, dt

    def relaxed(self) -> tuple[int, int]:
        """The exact steps of the current problem so far whose velocity bound, and whose hard rows, were relaxed
        (:data:`pipeline.robot.ik.active_set.VELOCITY_RELAXED`, ``PINS_RELAXED``; 0, 0 with ``active_set="passes"``);
        compare before and after a :meth:`solve` for that frame's."""
        from pipeline.robot.ik.active_set import PINS_RELAXED, VELOCITY_RELAXED

        stats = self.problem.exact_stats
        return int(stats[VELOCITY_RELAXED]), int(stats[PINS_RELAXED])

    def held_counts(self) -> tuple[int, int]:
        """The steps of the current problem so far that the held line search shrank, and that it refused
        (:data:`pipeline.robot.ik.held_search.SHRUNK`, ``REFUSED``; 0, 0 without it); compare before and after a
        :meth:`solve` for that frame's."""
        stats = self.problem.held_stats
        return int(stats[SHRUNK]), int(stats[REFUSED])

    def lowest_corner(self, q: Vec) -> float:
        """[m] height of the lowest floor corner at ``q`` (inf without corners)."""
        return min((f.lowest(self.kin, q) for f in self.floors), default=float("inf"))


@njit(cache=True)
def _valid_weights(points: Vec, rotations: Vec) -> bool:  # pragma: no cover - compiled
    """True when every weight of both (1-D) arrays is finite and >= 0 (nan fails the test)."""
    for w in points:
        if not 0.0 <= w < np.inf:
            return False
    for w in rotations:  # noqa: SIM110 - a plain loop compiles
        if not 0.0 <= w < np.inf:
            return False
    return True
