"""Held soles that the IK step let go: the frame solved again with a step that keeps them.

In stance riley holds each sole as an equality (:mod:`.feet`). On fast clips the per-frame solve's box step can
cycle and fall back to a step that breaks those rows (the IK's velocity box and the stance equalities at once): a
held sole slides or lifts by mm to cm in a frame and the next frame swings back, the whole robot with it (G1's
karate and breakdance clips: 10 % of the held frames, base accelerations of 4000 m/s², the breakdance's skate of
14.8 mm/frame). After each frame's solve :class:`PinRepair` measures how far the held soles are from their
targets; where one is further than ``tolerance``, the frame is solved again from the previous frame's solution with
:func:`pipeline.robot.ik.feasible_step.solve_holding` (the same tasks, weights and constraints; a step that never
leaves the box and holds the hard rows as far as it allows), and the solution whose held soles are closer is kept.
Where no pose within the joint limits holds both soles (G1's ankle roll at ±15° in a wide karate stance) they
still drift; the report lists those frames (``still_off_frames``).

:class:`HeldSoles` measures every retarget's held soles against their pins (the report's ``held_soles``) and counts
the frames whose exact step (``active_set = "exact"``, :mod:`pipeline.robot.ik.active_set`, which keeps the pins
and needs no repair) relaxed the velocity bound, or the pins where no pose within the joint limits holds them (the
report's ``active_set``), and the frames a held sole is off its pin though no step relaxed the pins
(``unheld_frames``): every linearised step held the rows, but the pose it reached does not (G1's wide karate
stance, where the frame's two Gauss–Newton steps flip between two poses). A frame whose step widened the velocity box
and still left a held sole off its pin is solved again with the soles weighted (:meth:`HeldSoles.settle`: the
report's ``settled_frames``), so that no joint runs at up to 8 times its bound for a pin it does not reach.

:class:`SoleGuard` (every active set, on by default) catches the held soles that the step turns over or throws off
their pins (G1's breakdance: 161 degrees, 2.6 m) where the pins are out of the legs' reach, and solves such a frame
again with the soles flat on the floor, free to slide (the report's ``held_release``;
``docs/results/held_soles_flip_8d9fc6f.md``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from plugins.riley.dropouts import ranges
from plugins.riley.lazy_kernel import LazyKernel

if TYPE_CHECKING:
    from pipeline.robot.ik import FrameIK, FrameTargets

TOLERANCE = 1e-3
"""[m] A held sole further than this from its pin is off it (``held_soles``; :meth:`HeldSoles.settle`)."""


class PinRepair:
    """Checks the soles ``ik`` holds (its point tasks from ``first_sole`` on) after each solve and solves a frame
    again where one is off its pin by more than ``tolerance`` [m] (module docstring)."""

    def __init__(self, ik: FrameIK, first_sole: int, tolerance: float) -> None:
        self.ik, self.first_sole, self.tolerance = ik, int(first_sole), float(tolerance)
        self.repaired: list[int] = []
        """The frames solved again."""
        self.left_off: list[int] = []
        """The frames whose held soles are still further than ``tolerance`` from their pins after it."""

    def offset(self, q: np.ndarray, pins: np.ndarray, held: np.ndarray) -> float:
        """[m] the largest distance of a held sole (``held`` (S,) bool) from its pin (``pins`` (S, 3)) at ``q``."""
        if not held.any():
            return 0.0
        pos, _ = self.ik.placements(q)
        return float(np.linalg.norm(pos[self.first_sole:][held] - pins[held], axis=1).max())

    def repair(self, t: int, q_prev: np.ndarray, q: np.ndarray, pins: np.ndarray, held: np.ndarray,
               iterations: int) -> np.ndarray:
        """Frame ``t``'s solution: ``q`` (the IK's, from ``q_prev``) if its held soles are within the tolerance of
        their pins, else the closer of it and the frame solved again by ``iterations`` holding steps."""
        off = self.offset(q, pins, held)
        if off <= self.tolerance:
            return q
        from pipeline.robot.ik.feasible_step import solve_holding

        self.repaired.append(t)
        again = solve_holding(self.ik.kin, q_prev, self.ik.tasks, self.ik.constraints, iterations)
        off_again = self.offset(again, pins, held)
        if off_again > self.tolerance:
            self.left_off.append(t)
        return again if off_again < off else q

    def report(self) -> dict[str, object]:
        """The report entry: the frames solved again and those still off their pins (counts and first ranges)."""
        done, left = np.array(self.repaired, dtype=int), np.array(self.left_off, dtype=int)
        return {"frames": int(done.size), "ranges": ranges(done, 10), "still_off_frames": int(left.size),
                "still_off_ranges": ranges(left, 10), "tolerance_mm": 1000 * self.tolerance}


class HeldSoles:
    """Per frame of a retarget of ``frames`` frames: the pins of the soles held (:meth:`record`) and whether the IK's
    exact step (``active_set = "exact"``) had to relax the velocity bound or the pins; :meth:`report` measures the
    output's held soles against their pins (every active set)."""

    def __init__(self, ik: FrameIK, frames: int, mode: str) -> None:
        self.ik, self.mode = ik, mode
        self.pins = np.zeros((frames, 2, 3))
        self.held = np.zeros((frames, 2), dtype=bool)
        self.velocity_relaxed: list[int] = []
        """The frames whose exact step relaxed the velocity bound to hold the pins (joint position limits kept)."""
        self.pins_relaxed: list[int] = []
        """The frames whose pins no pose within the joint limits holds: met in the least-squares sense."""
        self.settled: list[int] = []
        """The frames :meth:`settle` solved again with the held soles weighted."""
        self.shrunk: list[int] = []
        """The frames a step of which the IK's held line search shrank (``held_line_search``)."""
        self.refused: list[int] = []
        """The frames a step of which the held line search refused (no step length held the soles as well: the
        least-violating one taken)."""
        self._before = ik.relaxed()
        self._held_before = ik.held_counts()

    def record(self, t: int, pins: np.ndarray, held: np.ndarray) -> None:
        """Frame ``t`` solved: its pins (2, 3) and held soles (2,) bool; the IK's relaxations since the last call."""
        self.pins[t], self.held[t] = pins, held
        held_now = self.ik.held_counts()
        if held_now[0] > self._held_before[0]:
            self.shrunk.append(t)
        if held_now[1] > self._held_before[1]:
            self.refused.append(t)
        self._held_before = held_now
        if self.mode != "exact":  # the passes relax nothing (their cycling step is what held_soles measures)
            return
        now = self.ik.relaxed()
        if now[0] > self._before[0]:
            self.velocity_relaxed.append(t)
        if now[1] > self._before[1]:
            self.pins_relaxed.append(t)
        self._before = now

    def settle(self, t: int, q_prev: np.ndarray, q: np.ndarray, frame: FrameTargets, dt: float, iterations: int,
               q_before: np.ndarray | None) -> np.ndarray:
        """Frame ``t``'s solution after :meth:`record`: ``q``, unless its exact step relaxed the velocity bound and a
        held sole is still further than :data:`TOLERANCE` from its pin there (the widened box bought a faster joint,
        not the pin: in G1's wide karate stance no pose within the joint limits holds both soles, and the frame's
        two Gauss–Newton steps flip between two poses with a knee at 8 times its bound); then the frame solved again
        from ``q_prev`` as ``ik.solve`` did (``frame``, ``dt``, ``iterations``, ``q_before``) with the held soles as
        their weighted tasks, the floor points kept (the report's ``settled``)."""
        if self.mode != "exact" or not self.velocity_relaxed or self.velocity_relaxed[-1] != t \
                or not self.held[t].any():
            return q
        held = self.held[t]
        off = float(np.linalg.norm(self.ik.placements(q)[0][-2:][held] - self.pins[t][held], axis=1).max())
        if off <= TOLERANCE:
            return q
        soft = dataclasses.replace(frame, hard_points=None, hard_rotations=None)
        again = self.ik.solve(q_prev, soft, q_prev, dt=dt, iterations=iterations, q_before=q_before)
        self.settled.append(t)
        self._before = self.ik.relaxed()
        self._held_before = self.ik.held_counts()
        return again

    def report(self, sole_pos: np.ndarray, tolerance: float = TOLERANCE) -> dict[str, object]:
        """The report entries ``held_soles`` (the output's held soles ``sole_pos`` (2, T, 3) against their pins: the
        frames one is further than ``tolerance`` [m], the largest distance) and ``active_set``."""
        off = np.where(self.held, np.linalg.norm(np.swapaxes(sole_pos, 0, 1) - self.pins, axis=-1), 0.0)  # (T, 2)
        moved = np.flatnonzero((off > tolerance).any(axis=1))
        velocity, pins = np.array(self.velocity_relaxed, dtype=int), np.array(self.pins_relaxed, dtype=int)
        unheld = np.setdiff1d(moved, pins) if self.mode == "exact" else np.zeros(0, dtype=int)
        return {"held_soles": {"frames_held": int(self.held.any(axis=1).sum()), "frames_off": int(moved.size),
                               "off_ranges": ranges(moved, 10), "tolerance_mm": 1000 * tolerance,
                               "max_off_mm": 1000 * float(off.max(initial=0.0))},
                "active_set": {"mode": self.mode, "velocity_relaxed_frames": int(velocity.size),
                               "velocity_relaxed_ranges": ranges(velocity, 10), "pins_relaxed_frames": int(pins.size),
                               "pins_relaxed_ranges": ranges(pins, 10), "unheld_frames": int(unheld.size),
                               "unheld_ranges": ranges(unheld, 10), "settled_frames": len(self.settled),
                               "settled_ranges": ranges(np.array(self.settled, dtype=int), 10),
                               "line_search_shrunk_frames": len(self.shrunk),
                               "line_search_refused_frames": len(self.refused),
                               "line_search_refused_ranges": ranges(np.array(self.refused, dtype=int), 10)}}



GUARD_TOLERANCE = 0.15
"""[m] :class:`SoleGuard`: a held sole's centre further than this from its pin has been let go by the step. Above
the drift of a held sole whose pins no pose holds but whose step does not break down (G1's wide karate stance at its
time scale 71.6: up to 112 mm, 4 frames over 100 mm), so that such frames keep their least-squares pose; below the
first frame of a breakdown on G1's breakdance (0.2-1.2 m)."""
GUARD_TILT = 15.0
"""[deg] :class:`SoleGuard`: a held sole turned further than this from its target rotation has been let go. Above
the drift of the karate stance on G1 (10.7 degrees at most, G1's ankle roll range is ±15 degrees), below the
breakdance's flips (30-160 degrees)."""


class SoleGuard:
    """Held soles whose pins no pose reaches: the frame solved again with the soles kept flat on the floor, free to
    slide towards the body (issues #19, #25).

    Where the two soles' pins are further apart than the legs reach within the joint limits (G1's breakdance at its
    time scale 93.4, frames 4148-4197: both soles held, their pins 0.85 -> 1.03 m apart and 80 degrees apart in
    yaw, an ankle roll and a hip roll at their limits), the held rows (each sole's position and rotation, equalities
    of the step) have no solution. The Gauss–Newton step still solves them as equalities, linearised at stretched
    legs: its base and joint steps grow without bound, the box clips them, and in a few frames the "held" soles are
    metres off their pins and upside down (up to 2.6 m and 161 degrees), every next frame starting from there. The
    torque relief, the touchdown lead and the pin repair do not cause it (with the relief off the same frames flip);
    the floor points cannot stop it: they are left out while a sole's position is hard
    (:class:`pipeline.robot.ik.constraints.FloorPoints`).

    After each frame's solve, :meth:`check` measures each held sole against its target (position and rotation);
    where one is more than :data:`GUARD_TOLERANCE` or :data:`GUARD_TILT` off, the frame is solved again from the
    previous frame's solution with the held soles' horizontal rows as their weighted tasks (KKT softening
    ``1 / weight``), their height and rotation still equalities: a sole that cannot be held stays flat on the floor
    as near its pin as the other tasks let it. The solution whose held soles are nearer their target rotations is
    kept (the nearer its pins on a tie); the report lists the frames (``held_release``). The soles are indexed as
    riley lays its tasks out: the point tasks from ``first_sole`` on and the first orientation tasks."""

    def __init__(self, ik: FrameIK, first_sole: int, held: np.ndarray, tolerance: float = GUARD_TOLERANCE,
                 tilt: float = GUARD_TILT) -> None:
        self.ik, self.first_sole = ik, int(first_sole)
        self.held = np.asarray(held, dtype=bool)
        """(T, S) per frame, the soles whose position and rotation are both held (equalities of the step)."""
        self._any: list[bool] = [bool(v) for v in np.any(self.held, axis=1).reshape(-1)]  # per frame, read once
        self.tolerance, self.tilt = float(tolerance), float(np.radians(tilt))
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (q, positions, rotations) measured
        self.released: list[int] = []
        """The frames solved again with the held soles free to slide."""
        self.kept: list[int] = []
        """The frames of :attr:`released` whose slid solution was kept."""
        self.still_off: list[int] = []
        """The frames whose kept solution still has a held sole past :data:`GUARD_TILT` or :data:`GUARD_TOLERANCE`."""

    def placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``ik.placements(q)``, without the forward kinematics where ``q`` is the solution :meth:`check` last
        measured and returned (the next frame's limb reach reads them: the guard then costs no kinematics of its
        own)."""
        if self._last is not None and self._last[0] is q:
            return self._last[1], self._last[2]
        return self.ik.placements(q)

    def _errors(self, q: np.ndarray, frame: FrameTargets, held: np.ndarray) -> tuple[float, float]:
        """[m, rad] at ``q``: the held soles' largest distance from their pins and largest angle from their target
        rotations."""
        pos, rot = self.ik.placements(q)
        self._last = (q, pos, rot)
        off2, cos = _HELD_ERRORS(pos, rot, np.asarray(frame.points, dtype=float), np.asarray(frame.rotations,
                                 dtype=float), held, self.first_sole)
        return math.sqrt(off2), math.acos(min(max(cos, -1.0), 1.0))

    def check(self, t: int, q_prev: np.ndarray, q: np.ndarray, frame: FrameTargets, dt: float, iterations: int,
              q_before: np.ndarray | None) -> np.ndarray:
        """Frame ``t``'s solution: ``q`` (``ik.solve`` of ``frame`` from ``q_prev`` over ``dt`` [s], ``iterations``
        steps, ``q_before``; ``frame`` holds the soles of ``held[t]``) if its held soles are on their targets, else
        the better of it and the frame solved again with them free to slide (the class docstring)."""
        if not self._any[t]:
            return q
        held = self.held[t]
        off, angle = self._errors(q, frame, held)
        if off <= self.tolerance and angle <= self.tilt:
            return q
        self.released.append(t)
        tasks = [self.ik.points[self.first_sole + k] for k in np.flatnonzero(held).tolist()]
        weights = np.asarray(frame.point_weights, dtype=float)[self.first_sole:][held]
        saved = [task.softening for task in tasks]
        try:
            for task, w, soft in zip(tasks, weights.tolist(), saved, strict=True):
                task.softening = (1.0 / max(w, 1e-6), 1.0 / max(w, 1e-6), float(soft[2]))
            again = self.ik.solve(q_prev, frame, q_prev, dt=dt, iterations=iterations, q_before=q_before)
        finally:
            for task, soft in zip(tasks, saved, strict=True):
                task.softening = soft
        off2, angle2 = self._errors(again, frame, held)
        better = angle2 < angle - 1e-9 or (abs(angle2 - angle) <= 1e-9 and off2 < off)
        if better:
            self.kept.append(t)
            off, angle = off2, angle2
        if off > self.tolerance or angle > self.tilt:
            self.still_off.append(t)
        return again if better else q

    def report(self) -> dict[str, object]:
        """The report entry ``held_release``: the frames solved again with the held soles free to slide, those whose
        slid solution was kept, and those whose held soles are still past the guard's limits (counts and ranges)."""
        rel, kept, left = (np.array(v, dtype=int) for v in (self.released, self.kept, self.still_off))
        return {"frames": int(rel.size), "ranges": ranges(rel, 10), "kept_frames": int(kept.size),
                "kept_ranges": ranges(kept, 10), "still_off_frames": int(left.size),
                "still_off_ranges": ranges(left, 10), "tolerance_mm": 1000 * self.tolerance,
                "tilt_deg": float(np.degrees(self.tilt))}


def _held_errors(pos: np.ndarray, rot: np.ndarray, pins: np.ndarray, targets: np.ndarray, held: np.ndarray,
                 first: int) -> tuple[float, float]:  # pragma: no cover - compiled
    """The largest squared distance [m²] of a held sole (``held`` (S,) bool; sole k at ``pos[first + k]``, its
    rotation ``rot[k]``) from its pin in ``pins``, and the smallest ``(trace(R̄ᵀR) − 1) / 2`` (the cosine of its
    angle) against its target in ``targets``; (0, 1) where none is held."""
    off2, cos = 0.0, 1.0
    for k in range(held.shape[0]):
        if not held[k]:
            continue
        d = 0.0
        for i in range(3):
            e = pos[first + k, i] - pins[first + k, i]
            d += e * e
        c = 0.0
        for i in range(3):
            for j in range(3):
                c += rot[k, i, j] * targets[k, i, j]
        off2, cos = max(off2, d), min(cos, (c - 1.0) / 2.0)
    return off2, cos


_HELD_ERRORS = LazyKernel(_held_errors)
""":func:`_held_errors` compiled on its first call (:mod:`plugins.riley.lazy_kernel`: riley imports no numba)."""
