"""Torque relief: a retargeted pose too heavy to hold still is solved again with a static-torque task.

Why (``python -m benchmarks.retarget_quality``'s diagnosis): every pose whose static torque exceeded a joint's limit
on the shared clips (HOAP-2's breakdance; G1's walks, basketball, karate and jump twist) is in single support, the
other sole a few mm to cm above the ground, and the robot's centre of mass 0.1-0.25 m from the stance sole, so the
stance ankle (pitch or roll) or knee holds the whole body's weight on that lever arm. The human's pose scaled to the
robot puts its trunk there; no retiming changes a static torque, so those clips needed an infinite time scale.

After each frame's solve the static torques (:func:`pipeline.robot.feasibility.static_torques`, the preflight's
definition) are checked; where a joint's is over ``(1 − TORQUE_MARGIN)`` of its limit
(:func:`pipeline.robot.feasibility.planning_torque`), the frame is solved again from that solution with the same
tasks and constraints plus :class:`pipeline.robot.ik.torque_task.StaticTorque` on the joints over it: the keypoints
give way (mostly by moving the centre of mass over the stance sole) as little as the cap allows, within the joint,
velocity and floor bounds. Up to ``rounds`` times, a joint newly over its cap joining the active rows. Where the
pose it needs is more than one frame's joint velocity away (HOAP-2's breakdance, G1's jump twist and karate at
their own speed), the frame is solved again the same way without the joint velocity box (joint limits and floor
kept): a static overload no time scale cures becomes a joint moving faster than its limit, which retiming does
(the reported time scale grows; at a larger ``time_scale`` the frame has more joint travel and the bounded solve
may do). Frames still over after that are listed in the report (``still_over_frames``).

Under the exact active set (``active_set = "exact"``, :mod:`pipeline.robot.ik.active_set`) that re-solve relaxes in
the exact step's own order before it drops the box: the velocity box widened 2, 4, then 8 times
(:data:`pipeline.robot.ik.compiled_active_set.WIDEN`), then the widest with the held soles weighted
(``pins_weighted``), then none, the first whose solve brings the pose under its cap kept (the report's ``widened``,
frames per factor, ``inf`` for none). Straight without a box the exact step's
re-solve moved HOAP-2's breakdance arm at 411 rad/s (a need of 82 from one frame; the passes' worst there 151).

``margin`` (riley's ``torque_margin``) replaces ``TORQUE_MARGIN`` where given.

``held_line_search`` (riley's ``relief_held_search``; 0: off, the default) runs the re-solves, and only them, with
the held-row line search (:mod:`pipeline.robot.ik.held_search`, ``IKConfig.held_line_search``): a re-solve's step is
taken only as far as its pose holds the held soles no worse than the pose it left (corrected back onto them where
needed). The relief's steps are large (the static-torque rows pull the centre of mass over the stance sole); the
passes' linearised pins do not hold their pose in G1's wide karate stance, whose held soles the re-solves took up to
2.3 m off their pins at the time scale found. ``held_tolerance`` (riley's ``relief_held_tolerance``) replaces the
line search's :data:`pipeline.robot.ik.held_search.TOLERANCE` in them where given: a step may then leave a held sole
up to that far off (or as far as at its start), never further. G1's robot.toml states 5 and 0.2 m
(``docs/results/relief_held_search_347f94d.md``): its karate is found at 71.6 (89.0), reachable RMS 4.32 cm (5.46;
target 4.55), skate 0.62 mm/frame (9.2), its breakdance passes at 93.4 (refused at 68.9; reachable RMS 8.43 -> 8.89
cm), its five other clips as without. With 2e-4 m the karate's re-solves move no held sole off (41 did, by up to 1
m) but the jump twist is found at 53.7 (34.9): a few relief steps there take a sole 0.1-0.2 m off within the solve;
holding them, frame 623's right ankle roll needs 57.8 N·m by inverse dynamics at 34.9. HOAP-2 states neither.

Tried and not kept: planning a shift of the keypoint targets ahead of the frames over (smoothed over 0.1-0.3 s, in up
to 3 passes) gave G1's walk time scales of 21-38 instead of 23 at 1.2-3 times the cost, and HOAP-2's breakdance
stretch kept frames over all the same.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from plugins.riley.dropouts import ranges

if TYPE_CHECKING:
    from pipeline.robot.feasibility import Limit
    from pipeline.robot.ik import FrameIK, IKProblem
    from pipeline.robot.ik.constraints import VelocityBounds

ROUNDS = 3
"""Re-solves of one frame at most."""
ITERATIONS = 3
"""Gauss–Newton steps per re-solve."""
WEIGHT = 1e3
"""Weight of a relieved joint's row (per fraction of its torque limit; a keypoint's is 1-2 per metre)."""
SLACK = 0.02
"""A pose is still over after a re-solve when a static torque exceeds its cap by this share of its limit (within
the margin: the limit itself is ``TORQUE_MARGIN`` further)."""


class TorqueRelief:
    """Checks and relieves the poses :class:`pipeline.robot.ik.FrameIK` ``ik`` solves (its tasks, constraints and
    their per-frame settings, as of its last :meth:`~pipeline.robot.ik.FrameIK.solve`); build it after the IK's
    last ``set_floor_corners``."""

    def __init__(self, ik: FrameIK, effort_limit: Limit, rounds: int = ROUNDS, iterations: int = ITERATIONS,
                 margin: float | None = None, held_line_search: int = 0, held_tolerance: float | None = None) -> None:
        from pipeline.robot import feasibility
        from pipeline.robot.ik import IKConfig, IKProblem
        from pipeline.robot.ik.compiled_active_set import WIDEN
        from pipeline.robot.ik.constraints import VelocityBounds
        from pipeline.robot.ik.torque_task import StaticTorque

        robot = ik.robot
        limit = np.broadcast_to(np.asarray(effort_limit, dtype=float), (robot.n,))
        cap = feasibility.planning_torque(limit, feasibility.TORQUE_MARGIN if margin is None else margin)
        self.task = StaticTorque(robot, limit, cap, weight=WEIGHT)
        self.problem = IKProblem(ik.kin, [*ik.tasks, self.task], ik.constraints)
        unbounded = [c for c in ik.constraints if c is not ik.velocity and c is not ik.accel_bounds]
        self._ik = ik
        self._unbounded = IKProblem(ik.kin, [*ik.tasks, self.task], unbounded)
        self._widened: list[tuple[float, VelocityBounds, IKProblem]] = []
        """Under the exact active set: per factor of :data:`WIDEN`, the velocity box widened that many times and the
        problem with it in place of the velocity (and acceleration) box."""
        if ik.config.active_set == "exact":
            for factor in WIDEN:
                box = VelocityBounds(robot, factor * np.asarray(ik.velocity.limit, dtype=float))
                self._widened.append((factor, box, IKProblem(ik.kin, [*ik.tasks, self.task], [box, *unbounded])))
        self.config = IKConfig(iterations=iterations, release_bounds=ik.config.release_bounds,
                               active_set=ik.config.active_set, held_line_search=held_line_search)
        if held_tolerance is not None:
            self.config = dataclasses.replace(self.config, held_tolerance=held_tolerance)
        self.rounds = rounds
        self.relieved: list[int] = []
        """The frames solved again."""
        self.unbounded: list[int] = []
        """The frames the velocity bound kept over the cap, solved again without it."""
        self.left_over: list[int] = []
        """The frames still over their cap (by more than SLACK) after the last round."""
        self.widened: dict[float, int] = {factor: 0 for factor in (*WIDEN, math.inf)} if self._widened else {}
        """Under the exact active set: the frames of :attr:`unbounded` brought under their cap per widening factor
        (``inf``: with no velocity box)."""
        self.pins_weighted = 0
        """Under the exact active set: the frames of :attr:`unbounded` brought under their cap by the widest box with
        the held soles weighted."""

    def relieve(self, t: int, q: np.ndarray) -> np.ndarray:
        """Frame ``t``'s solution ``q`` (nq), solved again with the torque task if a joint's static torque is over
        its cap there (see the module docstring); else ``q`` itself."""
        if not self.task.over(q).any():
            return q
        self.relieved.append(t)
        q = self._rounds(q, self.problem)
        if self.task.over(q, SLACK).any():
            self.unbounded.append(t)
            q = self._widening(q) if self._widened else self._rounds(q, self._unbounded)
            if self.task.over(q, SLACK).any():
                self.left_over.append(t)
        return q

    def _widening(self, q: np.ndarray) -> np.ndarray:
        """``q`` solved again in the velocity boxes widened by :data:`WIDEN` in turn (each from the last one's
        solution, which lies in it), about the frame's own reference and time step, then in the widest with the held
        soles weighted (their tasks' weights), then with no velocity box (the soles held); the first under its cap
        kept, else the last's."""
        for factor, box, problem in self._widened:
            box.reference, box.dt = self._ik.velocity.reference, self._ik.velocity.dt
            q = self._rounds(q, problem)
            if not self.task.over(q, SLACK).any():
                self.widened[factor] += 1
                return q
        hard = [task for task in self._ik.tasks if task.hard]
        for task in hard:  # the widest box with the held soles weighted, as the exact step's last stage
            task.hard = False
        try:
            q = self._rounds(q, self._widened[-1][2])
        finally:
            for task in hard:
                task.hard = True
        if not self.task.over(q, SLACK).any():
            self.pins_weighted += 1
            return q
        q = self._rounds(q, self._unbounded)
        if not self.task.over(q, SLACK).any():
            self.widened[math.inf] += 1
        return q

    def _rounds(self, q: np.ndarray, problem: IKProblem) -> np.ndarray:
        for k in range(self.rounds):
            self.task.activate(q, keep=k > 0)
            q = problem.solve(q, self.config, residuals=False).q
            if not self.task.over(q, SLACK).any():
                break
        self.task.deactivate()
        return q

    def report(self) -> dict[str, object]:
        """The report entry: the frames relieved and those still over the cap (counts and first ranges)."""
        done, left = np.array(self.relieved, dtype=int), np.array(self.left_over, dtype=int)
        fast = np.array(self.unbounded, dtype=int)
        widened = {"widened": {f"{factor:g}": count for factor, count in self.widened.items()},
                   "pins_weighted": self.pins_weighted} if self.widened else {}
        return {"frames": int(done.size), "ranges": ranges(done, 10), "over_velocity_frames": int(fast.size),
                "over_velocity_ranges": ranges(fast, 10), "still_over_frames": int(left.size),
                "still_over_ranges": ranges(left, 10), **widened}
