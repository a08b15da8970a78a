"""Frame-by-frame retargeting IK: weighted keypoint and orientation tasks, hard joint bounds.

Each frame solves, by a few Gauss–Newton steps of :func:`pipeline.robot.ik.solver.solve` warm-started at
the previous frame,

    min_q  Σ_k w_k ‖p_k(q) − t_k‖² + Σ_o w_o ‖log(R_o(q)ᵀ R̄_o)‖² + λ_s ‖q ⊖ q_prev‖² + λ_p ‖q ⊖ q_nom‖²
    s.t.   lower ≤ q_joints ≤ upper,   |q_joints − q_prev,joints| ≤ v_max · dt,   z(c) ≥ 0 for every floor corner c

with one :class:`~.tasks.FramePosition` per point frame, one :class:`~.tasks.FrameOrientation` per orientation
frame, :class:`~.tasks.Smoothness`, :class:`~.tasks.Posture` and :class:`~.tasks.Damping`. A point or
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
from numpy.typing import ArrayLike, NDArray

from pipeline.robot.ik.constraints import FloorPoints, JointBounds, VelocityBounds
from pipeline.robot.ik.solver import Constraint, IKConfig, IKProblem
from pipeline.robot.ik.tasks import Damping, FrameOrientation, FramePosition, Kinematics, Posture, Smoothness, Task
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
        self.tasks: list[Task] = [*self.points, *self.orientations, self.smoothness, self.posture,
                                  Damping(robot, c.damping)]
        self.velocity = VelocityBounds(robot, c.velocity_limit)
        self.constraints: list[Constraint] = [JointBounds(robot), self.velocity]
        self.floors: list[FloorPoints] = []
        self.problem = IKProblem(self.kin, self.tasks, self.constraints)
        self._point_views: list[Vec] | None = None
        self._rotation_views: list[Vec] = []
        self._configs: dict[int, IKConfig] = {}

    def set_floor_corners(self, corners: Sequence[tuple[int, Vec]]) -> None:
        """Hard floor points: ``(k, offsets)`` pairs, ``offsets`` (C, 3) [m] in the frame of point frame ``k``
        (e.g. the four sole corners). Every solve keeps each of them at z ≥ 0 (see the module docstring)."""
        self.floors = [FloorPoints(self.points[int(k)].frame, o, unless=self.points[int(k)]) for k, o in corners]
        self.constraints = [JointBounds(self.robot), self.velocity, *self.floors]
        self.problem = IKProblem(self.kin, self.tasks, self.constraints)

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
        pos = np.array(self._point_views).reshape(-1, 3)
        rot = np.array(self._rotation_views).reshape(-1, 3, 3)
        return pos, rot

    def solve(self, q: Vec, targets: FrameTargets, q_prev: Vec, dt: float, iterations: int | None = None) -> Vec:
        """One frame: start at ``q`` (nq), reach ``targets`` within the velocity bound from ``q_prev`` over
        ``dt`` [s]; ``iterations`` Gauss–Newton steps (default ``config.iterations``)."""
        n_iter = self.config.iterations if iterations is None else iterations
        points, weights = np.asarray(targets.points, float), np.asarray(targets.point_weights, float)
        rots, rot_weights = np.asarray(targets.rotations, float), np.asarray(targets.rotation_weights, float)
        hard_p = (np.zeros(len(self.points), bool) if targets.hard_points is None
                  else np.asarray(targets.hard_points, bool))
        hard_r = (np.zeros(len(self.orientations), bool) if targets.hard_rotations is None
                  else np.asarray(targets.hard_rotations, bool))
        for task, point, weight, hard in zip(self.points, points, weights.tolist(), hard_p.tolist(), strict=True):
            task.target, task.weight, task.hard = point, weight, hard
        for rtask, rot, weight, hard in zip(self.orientations, rots, rot_weights.tolist(), hard_r.tolist(),
                                            strict=True):
            rtask.target, rtask.weight, rtask.hard = rot, weight, hard
        self.smoothness.reference = q_prev
        self.velocity.reference, self.velocity.dt = q_prev, dt
        if n_iter not in self._configs:
            self._configs[n_iter] = IKConfig(iterations=n_iter)
        return self.problem.solve(q, self._configs[n_iter], residuals=False).q

    def lowest_corner(self, q: Vec) -> float:
        """[m] height of the lowest floor corner at ``q`` (inf without corners)."""
        return min((f.lowest(self.kin, q) for f in self.floors), default=float("inf"))
