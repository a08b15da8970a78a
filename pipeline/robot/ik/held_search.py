"""A backtracking line search on each Gauss–Newton step with respect to the hard rows (issues #19, #25).

Each step of :class:`pipeline.robot.ik.solver.IKProblem` holds the hard rows to first order: ``J dq = r``. Where
the rows and the box cannot all hold (G1's wide karate stance: no pose within the joint limits holds both soles) or
the ``"passes"`` active set falls back to a clipped step, the pose the step reaches can hold them far worse than the
pose it left, and the next step (or frame) swings back: a frame's two steps flip between two poses and a held sole
leaves its pin by up to 15 cm. :class:`HeldSearch` accepts a step only if it does not make the hard rows' violation
worse than it was at the step's start beyond ``tolerance``, measured on the pose reached (not the linearisation):

    v_k(q) = the distance ‖t − p(q)‖ [m] of hard point task k from its target, the rotation angle [rad] of hard
             orientation task k from its target, or (one entry for the rest) the largest |row| of any other hard task
    accept q ⊕ α dq  iff  v_k(q ⊕ α dq) ≤ max(v_k(q), tolerance)  for every k

trying α = 1, ½, ¼, … (``halvings`` times). Where the pose ``q ⊕ α dq`` is not accepted, the second-order correction
is tried first (Nocedal & Wright §18.3): ``q ⊕ α dq ⊕ dc`` with ``dc`` the least-norm step that meets the hard rows
linearised there (their Gauss–Newton step alone; the joints clipped into the box again), accepted by the same test.
Where no α is accepted the step is refused: the trial (corrected or not) whose worst violation exceeds its allowance
least is taken, not the pose kept (α = 0): the held soles' pins move from frame to frame in a touch-down's lead, and
a pose kept while they move falls further behind (HOAP-2's breakdance, frames 2300-2900 at time scale 30: soles up
to 187 mm off with α = 0; G1's karate 3150-3600 at 90.9: 281 of 450 frames kept, keypoint RMS 14.2 cm, against 8
frames refused and 12.3 cm with the least-violating trial). A shrunk step stays in the box and above the floor
points' linearised heights wherever the full one was (both are convex and contain dq = 0 from a pose inside them),
so the only thing the search gives up is progress towards the soft tasks (the correction can leave it: the joints
are clipped into the box after it, the floor points are the solver's to hold). Deterministic: fixed step lengths, no
randomness. The violations of frame tasks are read from the live placement tables after ``framesForwardKinematics``
(compiled, into arrays laid out once per solve); any other hard task is computed by its own
:meth:`~.tasks.Task.compute` after a full :meth:`~.tasks.Kinematics.update`.

Opt-in (``IKConfig.held_line_search``, riley's ``held_line_search``; ``python -m benchmarks.retarget_acceleration
robot=hoap2|g1 --search held_line_search=5`` at a064cc3, riley's passes, rows in
``docs/results/retarget_acceleration_held_line_search_a064cc3.jsonl``). At the time scale each search found, the held
soles off their pins by more than 1 mm (frames, largest): HOAP-2 karate 1 (2.6 mm) -> 0, jump twist 5 (4.5 mm) -> 0,
breakdance 127 (246 mm) -> 102 (113 mm; skate 1.01 -> 0.35 mm/frame); G1 karate 567 (2332 mm; skate 9.2, RMS 12.3
cm) -> 28 (130 mm; skate 0.23, RMS 6.5 cm), jump twist 15 (34 mm) -> 5 (23 mm); HOAP-2's jump-twist reachable RMS
1.56 -> 1.46 cm; the PiG walk, basketball, squat and BVH walk unchanged. But the time scales found rise (HOAP-2
karate 8.7 -> 11.0, jump twist 12.9 -> 14.2, breakdance 30.2 -> 34.7; G1 jump twist 34.9 -> 48.5) and G1 karate's
search output is refused by the preflight (at 80.8: left ankle roll 52.7 N·m over 50; its second try needed 100.04 >
100): the corrected steps' accelerations cost torque. The karate retarget at time scale 1 runs at 0.90x the
defaults' frames/s (``benchmarks.retarget_speed --options``, load 4). At the passes' found scales, fixed, HOAP-2's
three clips are feasible with the line search too (the same need; jump twist reachable RMS 1.47 cm, breakdance's
soles at most 25 mm off, not 246): its higher found scales there come from the search's start, the time-scale-1
retarget needing more (karate 12.2 -> 60.2); G1's are not (karate at 90.9 needs 100.04, jump twist at 34.9 needs
48.5). A correction over the joints only (the floating base kept) and a 1 mm tolerance did not help
(``docs/results/retarget_held_line_search_a064cc3.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from pipeline.robot.ik.tasks import FrameOrientation, FramePosition, Kinematics, Task

Vec = NDArray[np.float64]
STATS = 4
"""Entries of :attr:`HeldSearch.stats`: steps searched, steps shrunk (accepted at α < 1), steps refused (none
accepted: the least-violating trial taken), second-order corrections tried."""
SEARCHED, SHRUNK, REFUSED, CORRECTED = range(STATS)
SOFTENING = 1e-12
"""Regularisation of the correction's ``J Jᵀ`` (rows that cannot all hold give way instead of a singular solve)."""
TOLERANCE = 2e-4
"""[m, rad] A hard row's violation up to this is never a reason to shrink a step (``IKConfig.held_tolerance``)."""


class HeldSearch:
    """The line search of one :class:`~pipeline.robot.ik.solver.IKProblem` on ``kin`` (module docstring)."""

    def __init__(self, kin: Kinematics) -> None:
        self.kin = kin
        self.stats = np.zeros(STATS, dtype=np.int64)
        """Counts over every solve (:data:`SEARCHED`, :data:`SHRUNK`, :data:`REFUSED`)."""
        self._tables = (kin.frame_translations(), kin.frame_rotations())
        self._points: list[FramePosition] = []
        self._rotations: list[FrameOrientation] = []
        self._others: list[Task] = []
        self._layout: tuple[NDArray[np.intp], Vec, NDArray[np.intp], Vec] = (
            np.zeros(0, np.intp), np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros((0, 3, 3)))
        self._start, self._now, self._allowed = np.zeros(1), np.zeros(1), np.zeros(1)
        self._hard: list[Task] = []
        self._jac, self._err = np.zeros((0, kin.nv)), np.zeros(0)
        self._rows: list[tuple[Task, Vec, Vec]] = []
        self.free = np.ones(kin.nv)
        """(nv,) 1 on the velocity variables a correction may move, 0 on the frozen ones (the solver sets it)."""

    def start(self, hard: Sequence[Task]) -> bool:
        """Lay out the hard tasks of a solve (their targets as set now); False where there are none (no search)."""
        self._points = [t for t in hard if type(t) is FramePosition]
        self._rotations = [t for t in hard if type(t) is FrameOrientation]
        self._others = [t for t in hard if type(t) not in (FramePosition, FrameOrientation)]
        p, r = self._points, self._rotations
        self._hard = list(hard)
        dims = np.cumsum([0, *(t.dim for t in hard)])
        if self._jac.shape[0] != dims[-1]:
            self._jac, self._err = np.zeros((int(dims[-1]), self.kin.nv)), np.zeros(int(dims[-1]))
        self._rows = [(t, self._jac[a:b], self._err[a:b]) for t, a, b in zip(hard, dims[:-1], dims[1:], strict=True)]
        size = len(p) + len(r) + 1
        if self._start.shape[0] != size:
            self._start, self._now, self._allowed = np.zeros(size), np.zeros(size), np.zeros(size)
        self._layout = (np.array([t.frame for t in p], dtype=np.intp),
                        np.array([t.target for t in p]).reshape(len(p), 3),
                        np.array([t.frame for t in r], dtype=np.intp),
                        np.array([t.target for t in r]).reshape(len(r), 3, 3))
        return bool(hard)

    def measure_start(self, q: Vec) -> None:
        """The violations at the step's start ``q``, whose placements (and Jacobians) ``kin`` holds now."""
        self._violations(q, self._start)

    def advance(self, q: Vec, dq: Vec, lo: Vec, hi: Vec, halvings: int, tolerance: float,
                move: Callable[[Vec, Vec, Vec, Vec], Vec]) -> Vec:
        """The pose ``move(q, α dq, lo, hi)`` (the step taken, the joints clipped into [lo, hi]) of the largest α in
        1, ½, … (``halvings`` halvings) whose violations are no worse than the start's (each at most ``max(start,
        tolerance)``), each trial corrected onto the hard rows where it alone is not; else the trial that exceeds
        its allowance least (module docstring); ``kin``'s placements are then those of some trial (the solver
        updates them before it reads them)."""
        stats = self.stats
        stats[SEARCHED] += 1
        allowed = np.maximum(self._start, tolerance, out=self._allowed)
        alpha, best, best_excess = 1.0, q, np.inf
        for k in range(halvings + 1):
            trial = move(q, dq if k == 0 else alpha * dq, lo, hi)
            self._place(trial)
            self._violations(trial, self._now)
            if not _within(self._now, allowed):  # the second-order correction: back onto the hard rows
                trial = move(trial, self._correction(trial), lo, hi)
                self._place(trial)
                self._violations(trial, self._now)
                stats[CORRECTED] += 1
            excess = _excess(self._now, allowed)
            if excess <= 0.0:
                if k:
                    stats[SHRUNK] += 1
                return trial
            if excess < best_excess:
                best, best_excess = trial, excess
            alpha *= 0.5
        stats[REFUSED] += 1
        return best

    def _correction(self, q: Vec) -> Vec:
        """(nv,) the least-norm ``dc`` with ``J dc = r`` for the hard rows at ``q`` (their Gauss–Newton step alone,
        over the variables :attr:`free`): the pose ``q ⊕ dc`` is back on them to second order."""
        kin = self.kin
        kin.update(q)
        for t, jac, err in self._rows:
            t.compute(kin, q, jac, err)
        jac = self._jac * self.free
        gram = jac @ jac.T
        gram[np.diag_indices_from(gram)] += SOFTENING
        correction: Vec = jac.T @ np.linalg.solve(gram, self._err)
        return correction

    def _place(self, q: Vec) -> None:
        kin = self.kin
        if self._others:
            kin.update(q)
        else:
            pin.framesForwardKinematics(kin.model, kin.data, q)

    def _violations(self, q: Vec, out: Vec) -> None:
        """``out`` (P + O + 1,): each hard point task's and orientation task's violation, then the other hard tasks'
        largest, at ``q`` (placements current)."""
        kin = self.kin
        frames_p, targets_p, frames_r, targets_r = self._layout
        table_t, table_r = self._tables
        if table_t is not None and table_r is not None:
            _frame_violations(table_t, table_r, frames_p, targets_p, frames_r, targets_r, out)
        else:
            pos = np.array([kin.translation(int(f)) for f in frames_p]).reshape(-1, 3)
            rot = np.array([kin.rotation(int(f)) for f in frames_r]).reshape(-1, 3, 3)
            _frame_violations(pos, rot, np.arange(len(pos), dtype=np.intp), targets_p,
                              np.arange(len(rot), dtype=np.intp), targets_r, out)
        worst = 0.0
        for t in self._others:
            jac, err = np.empty((t.dim, kin.nv)), np.empty(t.dim)
            t.compute(kin, q, jac, err)
            worst = max(worst, float(np.abs(err).max(initial=0.0)))
        out[-1] = worst


@njit(cache=True)
def _excess(now: Vec, allowed: Vec) -> float:  # pragma: no cover - compiled
    """The largest ``now − allowed`` over the tasks (> 0: a violation made worse; nan: inf)."""
    worst = -np.inf
    for k in range(now.shape[0]):
        e = now[k] - allowed[k]
        if e != e:
            return np.inf
        worst = max(worst, e)
    return worst


@njit(cache=True)
def _within(now: Vec, allowed: Vec) -> bool:  # pragma: no cover - compiled
    for k in range(now.shape[0]):  # noqa: SIM110 - a plain loop compiles
        if not now[k] <= allowed[k]:  # nan is never within
            return False
    return True


@njit(cache=True)
def _frame_violations(table_t: Vec, table_r: Vec, frames_p: NDArray[np.intp], targets_p: Vec,
                      frames_r: NDArray[np.intp], targets_r: Vec, out: Vec) -> None:  # pragma: no cover - compiled
    """``out[k]``: ‖target − p‖ of point frame ``frames_p[k]`` (a row of ``table_t``); ``out[P + k]``: the angle of
    ``Rᵀ R̄`` of orientation frame ``frames_r[k]`` (``atan2(‖skew‖, (tr − 1) / 2)``, exact at small angles as at
    large)."""
    n_p = frames_p.shape[0]
    for k in range(n_p):
        f = frames_p[k]
        s = 0.0
        for a in range(3):
            e = targets_p[k, a] - table_t[f, a]
            s += e * e
        out[k] = np.sqrt(s)
    for k in range(frames_r.shape[0]):
        f = frames_r[k]
        c = 0.5 * (_rel(table_r, f, targets_r, k, 0, 0) + _rel(table_r, f, targets_r, k, 1, 1)
                   + _rel(table_r, f, targets_r, k, 2, 2) - 1.0)
        x = _rel(table_r, f, targets_r, k, 2, 1) - _rel(table_r, f, targets_r, k, 1, 2)
        y = _rel(table_r, f, targets_r, k, 0, 2) - _rel(table_r, f, targets_r, k, 2, 0)
        z = _rel(table_r, f, targets_r, k, 1, 0) - _rel(table_r, f, targets_r, k, 0, 1)
        out[n_p + k] = np.arctan2(0.5 * np.sqrt(x * x + y * y + z * z), c)


@njit(cache=True)
def _rel(table_r: Vec, f: int, targets_r: Vec, k: int, a: int, b: int) -> float:  # pragma: no cover - compiled
    """Entry (a, b) of ``Rᵀ R̄``: frame ``f``'s rotation transposed times target ``k``."""
    return float(table_r[f, 0, a] * targets_r[k, 0, b] + table_r[f, 1, a] * targets_r[k, 1, b]
                 + table_r[f, 2, a] * targets_r[k, 2, b])
