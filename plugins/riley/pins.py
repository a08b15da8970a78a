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
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from plugins.riley.dropouts import ranges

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
