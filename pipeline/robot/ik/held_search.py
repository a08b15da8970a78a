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
is tried first (Nocedal & Wright §18.3): ``q ⊕ α dq ⊕ dc`` with ``dc`` the step's own bounded problem solved again
at the trial pose for the hard rows alone, accepted by the same test:

    min_dc  ½ dcᵀ H dc              (H: the step's soft tasks' normal matrix at its start, regularisation included)
    s.t.    J dc = r                 for every hard stacked task, linearised at the trial (softened as in the
                                     step; a hard diagonal task, which no caller sets, is not among them)
            lo ≤ q_j + dc_j ≤ hi     the step's box (joint limits ∩ velocity ∩ acceleration bounds)
            dc_k = 0                 for every frozen variable
            z_c + J_c dc ≥ 0         for every floor point the step holds, at the trial

by the step's own active set (:func:`.compiled_step.box_solve`, then its floor passes): the correction moves the
variables the soft tasks miss least (the floating base is unbounded but weighted as in the step, not free), never
leaves the box (up to 16f5ac3 it was the least-norm step over every variable, then clipped into the box: the clip
broke the rows it had restored, the floating base took the rest unweighted and the floor points were not held).
Where no α is accepted the step is refused: the trial (corrected or not) whose worst violation exceeds its allowance
least is taken, not the pose kept (α = 0): the held soles' pins move from frame to frame in a touch-down's lead, and
a pose kept while they move falls further behind (HOAP-2's breakdance, frames 2300-2900 at time scale 30: soles up
to 187 mm off with α = 0; G1's karate 3150-3600 at 90.9: 281 of 450 frames kept, keypoint RMS 14.2 cm, against 8
frames refused and 12.3 cm with the least-violating trial). A shrunk step stays in the box and above the floor
points' linearised heights wherever the full one was (both are convex and contain dq = 0 from a pose inside them),
and so does the correction (its problem is bounded by them), so the only thing the search gives up is progress
towards the soft tasks. Deterministic: fixed step lengths, no randomness. The violations of frame tasks are read
from the live placement tables after ``framesForwardKinematics`` (compiled, into arrays laid out once per solve); any
other hard task is computed by its own :meth:`~.tasks.Task.compute` after a full :meth:`~.tasks.Kinematics.update`.

Opt-in (``IKConfig.held_line_search``, riley's ``held_line_search``). ``python -m benchmarks.retarget_acceleration
robot=hoap2|g1 --search held_line_search=5`` at 2e1ee48 against 16f5ac3 (the least-norm correction), riley's passes
in the same rows (``docs/results/retarget_held_line_search_2e1ee48.md``), at the time scale each search found: G1's
karate is found at 71.4 and passes the preflight (passes 89.0, its soles off their pins in 567 frames by up to 2332 mm,
reachable RMS 5.46 cm, skate 9.2 mm/frame; the least-norm correction 80.8, refused), its soles off in 22 frames (at
most 169 mm), reachable RMS 4.37 cm, skate 0.25 mm/frame: both G1 targets met; G1's breakdance is found at 79.4 and
passes (passes: refused) but its reachable RMS is 11.4 cm (8.4); the BVH walk 16.9 (21.4). It stays opt-in: G1's
jump twist is found at 47.3 (passes 34.9; its need at 34.9 is 47.27, set where the torque relief solves frames
614-633 again, which it does not with the passes), reachable RMS 4.75 cm (4.548, target 4.55); HOAP-2's jump twist
15.6 (9.1; at 9.1 it needs 12.37, reachable RMS 1.54 cm against 1.32) and breakdance 36.4 (33.0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from pipeline.robot.ik import compiled_step
from pipeline.robot.ik.constraints import FloorPoints
from pipeline.robot.ik.tasks import FrameOrientation, FramePosition, Kinematics, Task

Vec = NDArray[np.float64]
STATS = 4
"""Entries of :attr:`HeldSearch.stats`: steps searched, steps shrunk (accepted at α < 1), steps refused (none
accepted: the least-violating trial taken), second-order corrections tried."""
SEARCHED, SHRUNK, REFUSED, CORRECTED = range(STATS)
REGULARISATION = 1e-9
"""Added to the diagonal of the correction's ``H``: positive definite even where the step has no regularisation task."""
TOLERANCE = 2e-4
"""[m, rad] A hard row's violation up to this is never a reason to shrink a step (``IKConfig.held_tolerance``)."""


@dataclass
class StepShare:
    """What the correction shares with the solve's step (the solver's arrays, read when a correction is tried):
    ``jac`` (M, nv) every stacked task's rows at the step's start, ``sw`` (M,) their square-root soft weights (0 on
    hard rows), ``diag_w`` (nv,) the regularisation tasks' weights summed, ``eps`` (H,) the hard rows' softenings in
    the hard tasks' order, the floor points the step holds, and whether its box solve releases bounds. The default:
    no soft task (``H`` = the regularisation alone), no floor point."""

    jac: Vec = field(default_factory=lambda: np.zeros((0, 0)))
    sw: Vec = field(default_factory=lambda: np.zeros(0))
    diag_w: Vec | None = None
    eps: Vec | None = None
    floors: Sequence[FloorPoints] = ()
    release: bool = False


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
        self.frozen = np.zeros(kin.nv, dtype=bool)
        """(nv,) True on the velocity variables a correction keeps (the frozen ones; the solver sets it)."""
        self._share = StepShare()
        self._metric: Vec | None = None  # the correction's H for the current step (made on its first correction)
        self._box_stats = np.zeros(compiled_step.STATS, dtype=np.int64)
        self._key: tuple[tuple[int, int], ...] | None = None  # the hard tasks laid out (ids, frames)

    def start(self, hard: Sequence[Task], share: StepShare | None = None) -> bool:
        """Lay out the hard tasks of a solve (their targets as set now) and what the correction shares with its step
        (None: :class:`StepShare`'s default); False where there are no hard tasks (no search). The layout is kept
        while the same task objects (with the same frames) are hard; only their targets are read again."""
        self._share = share if share is not None else StepShare()
        key = tuple((id(t), getattr(t, "frame", -1)) for t in hard)
        if key != self._key:
            self._lay_out(hard)
            self._key = key
        _, targets_p, _, targets_r = self._layout
        for k, point in enumerate(self._points):
            targets_p[k] = point.target
        for k, rotation in enumerate(self._rotations):
            targets_r[k] = rotation.target
        return bool(hard)

    def _lay_out(self, hard: Sequence[Task]) -> None:
        """The arrays of :meth:`start` for the tasks ``hard`` (kept alive in ``_hard``, so their ids stay theirs)."""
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
        self._layout = (np.array([t.frame for t in p], dtype=np.intp), np.zeros((len(p), 3)),
                        np.array([t.frame for t in r], dtype=np.intp), np.zeros((len(r), 3, 3)))

    def measure_start(self, q: Vec) -> None:
        """The violations at the step's start ``q``, whose placements (and Jacobians) ``kin`` holds now."""
        self._violations(q, self._start)
        self._metric = None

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
                trial = move(trial, self.correction(trial, lo, hi), lo, hi)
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

    def correction(self, q: Vec, lo: Vec, hi: Vec) -> Vec:
        """(nv,) the correction ``dc`` at the trial pose ``q`` (its joints within ``[lo, hi]``, the step's box): the
        step's problem for the hard rows alone (module docstring), so ``q ⊕ dc`` is back on them to second order,
        inside the box and above the floor points' linearised heights."""
        kin, share = self.kin, self._share
        kin.update(q)
        for t, jac, err in self._rows:
            t.compute(kin, q, jac, err)
        h = self._metric if self._metric is not None else self._step_metric()
        nv = kin.nv
        lo_d, hi_d = np.full(nv, -np.inf), np.full(nv, np.inf)
        np.subtract(lo, q[7:], out=lo_d[6:])
        np.subtract(hi, q[7:], out=hi_d[6:])
        np.minimum(lo_d, 0.0, out=lo_d)  # dc = 0 stays feasible (a trial clipped onto the box up to rounding)
        np.maximum(hi_d, 0.0, out=hi_d)
        eps = share.eps if share.eps is not None else np.zeros(self._err.shape[0])
        zero = np.zeros(nv)
        stats = self._box_stats
        dc: Vec = compiled_step.box_solve(h, zero, self._jac, self._err, lo_d, hi_d, eps, self.frozen,
                                          compiled_step.PASSES, share.release, stats)
        if share.floors:
            parts = [c.rows(kin) for c in share.floors]
            rows, z = np.concatenate([r for r, _ in parts]), np.concatenate([z for _, z in parts])
            dc = compiled_step.floor_passes(rows, z, dc, h, zero, self._jac, self._err, lo_d, hi_d, eps, self.frozen,
                                            share.release, stats)
        return dc

    def _step_metric(self) -> Vec:
        """(nv, nv) the correction's ``H``: ``(sw ⊙ J)ᵀ (sw ⊙ J) + diag(diag_w)`` of the step (its soft rows at its
        start), plus :data:`REGULARISATION`; kept for the step's other trials."""
        share, nv = self._share, self.kin.nv
        if share.jac.shape[0]:
            js = share.jac * share.sw[:, None]
            h = js.T @ js
        else:
            h = np.zeros((nv, nv))
        h[np.diag_indices(nv)] += (share.diag_w if share.diag_w is not None else 0.0) + REGULARISATION
        self._metric = h
        return h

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
