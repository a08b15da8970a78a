"""The inverse-kinematics solve of the pipeline: tasks (:mod:`.tasks`) and constraints (:mod:`.constraints`)
in, a configuration out. Retargeting (:class:`pipeline.robot.ik.frame_ik.FrameIK`), the footstep walk
(:class:`pipeline.control.walk_ik.WalkIK`) and CoM shifting (:class:`pipeline.control.com_shift.ComShifter`)
are each a set of tasks given to :func:`solve`.

Each Gauss–Newton step solves, at the current ``q``,

    min_dq  Σ_soft ‖√w ⊙ (J dq − r)‖² + Σ_diagonal w ⊙ (dq − r)²        (Posture, Smoothness, Damping)
    s.t.    J dq = r                   for every hard task (row softened by −ε λ in the KKT system)
            lo ≤ q_j + dq_j ≤ hi       the intersection of every box (joint limits, velocity and acceleration
                                       bounds; one that misses the earlier ones pins to their nearest edge)
            dq_k = 0                   for every frozen variable
            z_c + J_c dq ≥ 0           for every active floor point

as one KKT system: joints whose step leaves the box are fixed at the bound and the system solved again
(:func:`box_solve`, an active set), then floor points the step would take below z = 0 are held on it by
equality rows and the step solved again (at most 3 passes); ``IKConfig(active_set="exact")`` solves the box by the
warm-started primal active set of :mod:`.active_set` instead, which keeps the hard rows and relaxes the velocity
bound first where they and the box cannot all hold (opt-in; :mod:`.active_set` says why); ``IKConfig(held_line_search=
k)`` takes a step only as far as the pose reached holds the hard rows no worse than the pose it left (up to ``k``
halvings, a second-order correction; opt-in, :mod:`.held_search` says why). The step is scaled so
that no joint moves more
than ``max_step``; ``q ← q ⊕ dq`` and the free joints are clipped into the box. After the last step the
floating base rises by the depth of the lowest floor point still below z = 0 (``raise_base``).

Priority: hard tasks are the primary level and soft tasks are minimised within them (at first order, in
the null space of the hard rows). That is what the task-priority formula eq. 4.24 (q̇ = J₁⁺r₁ +
(J₂N₁)⁺(r₂ − J₂J₁⁺r₁), :func:`pipeline.control.pseudo_inverse.task_priority`) computes with exact inverses:
the minimiser of ‖J₂q̇ − r₂‖ among the solutions of J₁q̇ = r₁. The differences: here the damping (the
:class:`~.tasks.Damping` task) regularises the step as a whole, whereas eq. 4.24's damped inverses also soften
the primary task (reached over the iterations instead of within each step); the minimum-norm choice among
equally good secondary solutions is the damping's and the regularisation tasks' choice; frozen variables are
fixed exactly instead of carrying a large weight in a weighted pseudo-inverse (eq. 4.14).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.errors import InputError
from pipeline.robot.ik import active_set, box, compiled_active_set, compiled_step, held_search
from pipeline.robot.ik.box import box_solve as box_solve  # the public box solve, as before
from pipeline.robot.ik.constraints import (
    AccelerationBounds,
    FloorPoints,
    JointBounds,
    VelocityBounds,
    intersect_box,
)
from pipeline.robot.ik.frame_rows import OrientationRows, PointRows, batched, soft_weights
from pipeline.robot.ik.tasks import Damping, FramePosition, Kinematics, Task, softenings_set, weights_set

Vec = NDArray[np.float64]
Constraint = JointBounds | VelocityBounds | AccelerationBounds | FloorPoints
ACTIVE_SETS = ("passes", "exact")
""":attr:`IKConfig.active_set`'s values."""


@dataclass(frozen=True)
class IKConfig:
    """Options of one :func:`solve`."""

    iterations: int = 20
    """Gauss–Newton steps at most."""
    tolerance: float | None = None
    """Stop once every converging task's residual (largest |row|) is below this; the residuals are then
    measured at the returned q (one more evaluation when the steps run out). None: exactly ``iterations``
    steps, residuals as of the last step's linearisation."""
    max_step: float = math.inf
    """[rad] largest joint change per step (the whole step is scaled down): a far start converges."""
    compiled: bool = True
    """Each step's linear algebra by :mod:`.compiled_step` (numba); False: the numpy reference (:mod:`.box`), the
    code of before issue #24 bit for bit. They agree to rounding (tests/robot/test_ik_compiled.py)."""
    release_bounds: bool = False
    """Let :func:`box_solve` release a bound whose multiplier pulls its variable back inside the box (a primal
    active set; see there): the per-frame retarget, whose steps overshoot its velocity box far."""
    active_set: str = "passes"
    """How each step meets its box: "passes", :func:`box_solve`'s fix / release passes (where they cycle, a clipped
    step that can break the hard rows); "exact", the warm-started primal active set of :mod:`.active_set`, which
    keeps the hard rows, relaxing the velocity bound first where the box and they cannot all hold
    (``release_bounds`` is then unused; :attr:`IKProblem.exact_stats` counts the relaxed steps)."""
    held_line_search: int = 0
    """Halvings a step may take where the pose it reaches holds the hard rows worse than the pose it left
    (:mod:`.held_search`: α = 1, ½, … tried, each corrected back onto the rows where needed; :attr:`IKProblem.
    held_stats` counts them); 0: every step taken whole, as before."""
    held_tolerance: float = held_search.TOLERANCE
    """[m, rad] The line search's tolerance: a hard row's violation up to this never shrinks a step."""

    def __post_init__(self) -> None:
        if self.iterations < 0 or not (self.tolerance is None or self.tolerance >= 0) or not self.max_step > 0:
            raise InputError(f"IKConfig: iterations = {self.iterations} must be >= 0, tolerance = {self.tolerance} "
                             f">= 0 and max_step = {self.max_step} rad > 0")
        if self.held_line_search < 0 or not self.held_tolerance >= 0:
            raise InputError(f"IKConfig: held_line_search = {self.held_line_search} must be >= 0 and held_tolerance "
                             f"= {self.held_tolerance} >= 0")
        if self.active_set not in ACTIVE_SETS:
            raise InputError(f"IKConfig: active_set = {self.active_set!r} must be one of {', '.join(ACTIVE_SETS)}")


@dataclass(frozen=True)
class IKResult:
    q: Vec
    """(nq,) the solved configuration."""
    steps: int
    """Gauss–Newton steps taken."""
    error: float
    """Largest |residual row| of the converging tasks at ``q`` (nan without a tolerance)."""
    residuals: tuple[Vec, ...]
    """Each task's residual at the last evaluation (at ``q`` with a tolerance), in the tasks' order."""


class IKProblem:
    """Tasks and constraints laid out once: each task's rows are views of preallocated stacked arrays, so a
    problem solved every frame (retargeting) builds them once. Weights, hard flags, targets and boxes are
    read at each :meth:`solve`; the list of tasks is fixed."""

    def __init__(self, kin: Kinematics, tasks: Sequence[Task], constraints: Sequence[Constraint] = (),
                 frozen: NDArray[np.bool_] | None = None) -> None:
        nv = self.nv = kin.nv
        self.kin, self.tasks = kin, list(tasks)
        self._stacked = [t for t in self.tasks if not t.diagonal]
        self._dims = [t.dim for t in self._stacked]
        bounds = np.cumsum([0, *self._dims])
        self._jac, self._err = np.zeros((int(bounds[-1]), nv)), np.zeros(int(bounds[-1]))
        diag_err = np.empty((len(self.tasks) - len(self._stacked), nv))
        self._views: list[tuple[Task, Vec, Vec]] = []  # each task's rows of the stacked arrays (filled in place)
        no_rows = np.empty((0, nv))
        rows = diags = 0
        for t in self.tasks:
            if t.diagonal:
                self._views.append((t, no_rows, diag_err[diags]))
                diags += 1
            else:
                self._views.append((t, self._jac[bounds[rows]:bounds[rows + 1]],
                                    self._err[bounds[rows]:bounds[rows + 1]]))
                rows += 1
        self._diagonal = [(t, e) for t, _, e in self._views if t.diagonal]
        self._bounds = bounds.astype(np.intp)
        self._frames = np.array([t.frame if batched(t) else -1 for t in self._stacked],  # type: ignore[attr-defined]
                                dtype=np.intp)
        self._live = self._frames.copy()  # a solve's: -1 where a frame task is skipped (frame_rows.soft_weights)
        self._sw = np.empty(int(bounds[-1]))
        self._groups, self._single = _rows_plan(kin, self._stacked, self._jac, self._err, bounds, self._live)
        self._weights = np.zeros(int(bounds[-1]))  # every stacked task's row weights: each task's are a view
        self._weight_views = [self._weights[bounds[k]:bounds[k + 1]] for k in range(len(self._stacked))]
        self._js, self._ew = np.empty_like(self._jac), np.empty_like(self._err)  # the normal equations' arrays
        self._h, self._g = np.empty((nv, nv)), np.empty(nv)
        self._h_diag = self._h.reshape(-1)[:: nv + 1]  # a view: h's diagonal
        for t, j, e in self._views:  # Damping's residual is 0 at every q: written once, here
            if type(t) is Damping:
                t.compute(kin, np.zeros(kin.robot.nq), j, e)
        self._single += [(t, j, e) for t, j, e in self._views if t.diagonal and type(t) is not Damping]
        self.fixed = np.zeros(nv, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)
        self._free_j = ~self.fixed[6:]
        self._all_free = bool(self._free_j.all())
        self._boxes = [c for c in constraints if not isinstance(c, FloorPoints)]
        self._floors = [c for c in constraints if isinstance(c, FloorPoints)]
        self._raising = [c for c in self._floors if c.raise_base]
        self._diag_err = diag_err  # row k: the k-th diagonal task's residual
        self._diag_plans: dict[tuple[bool, ...], _DiagonalPlan] = {}  # hard flags -> soft, pulling, hard ones
        self._floor_buffers: dict[tuple[int, ...], tuple[Vec, Vec, list[tuple[FloorPoints, Vec, Vec]]]] = {}
        self._hard_cache: dict[tuple[int, tuple[bool, ...]], tuple[NDArray[np.bool_], NDArray[np.intp], Vec]] = {}
        self._no_extra = (np.zeros((0, nv)), np.zeros(0), np.zeros(0))
        self._no_floor = (np.zeros((0, nv)), np.zeros(0))
        self.stats = np.zeros(compiled_step.STATS, dtype=np.int64)
        """The compiled steps' counts (:mod:`.compiled_step`), over every solve of this problem."""
        self.exact_stats = np.zeros(active_set.STATS, dtype=np.int64)
        """The exact steps' counts (:data:`.active_set.STATS`: solves, steps, working-set changes, capped solves,
        steps whose velocity bound or hard rows were relaxed), over every solve of this problem."""
        self.side = np.zeros(nv, dtype=np.int8)
        """The exact step's working set (−1 at the lower bound, +1 at the upper, 0 free): each step starts from the
        last one's (warm start, from iteration to iteration and solve to solve)."""
        self._positions = [c for c in constraints if isinstance(c, JointBounds)]
        self._unbounded = (np.full(nv - 6, -np.inf), np.full(nv - 6, np.inf))  # copied: a box's start
        self._weights_seen = -1  # weights_set() when the stacked tasks last shared self._weights
        self._diag_kept: tuple[tuple[object, ...], _Diagonal] | None = None  # _diagonal_terms' last (key, terms)
        self._held: held_search.HeldSearch | None = None  # made on the first solve with a held line search

    def solve(self, q: Vec, config: IKConfig = IKConfig(), residuals: bool = True) -> IKResult:
        """Start at ``q`` (nq) and step towards the tasks under the constraints (module docstring);
        ``residuals=False`` leaves :attr:`IKResult.residuals` empty (no copies, for a solve per frame)."""
        kin, err, free_j = self.kin, self._err, self._free_j
        stacked = self._stacked
        hard, hard_rows, eps = self._hard_layout()
        tol = config.tolerance
        sw = self._sw  # √weight, 0: hard; a soft frame task of weight 0 skipped where nothing reads its rows
        soft_weights(self.stacked_weights(), hard, sw, self._bounds, self._frames, self._live,
                     config.compiled and tol is None and not residuals and not config.held_line_search)
        converging = np.repeat([t.converge for t in stacked], self._dims).astype(bool) if tol is not None else hard
        diag = self._diagonal_terms()
        lo_q, hi_q = self._joint_box()
        q = np.array(q, dtype=float)
        error, steps = math.nan, 0
        groups, single = self._groups, self._single
        active_floors = [c for c in self._floors if c.active]
        converging_diag = [e for t, e in self._diagonal if t.converge] if tol is not None else []
        for group in groups:
            group.load_targets()
        search = self._held_search(config.held_line_search, hard_rows, held_search.StepShare(
            self._jac, sw, diag.weight, eps, active_floors, config.release_bounds))
        for it in range(config.iterations + int(tol is not None)):
            kin.update(q)
            for group in groups:
                group.compute()
            for t, j, e in single:
                t.compute(kin, q, j, e)
            if tol is not None:
                error = float(max((np.abs(p).max() for p in (err[converging], *converging_diag) if p.size),
                                  default=0.0))
                if error < tol or it == config.iterations:
                    break
            if search is not None:
                search.measure_start(q)
            lo_c, hi_c = lo_q, hi_q  # the box the step is clipped into
            if config.active_set == "exact":
                lo_p, hi_p = self._position_box()
                dq, stage = self._exact_step(q, sw, hard_rows, eps, diag, lo_q, hi_q, lo_p, hi_p, active_floors,
                                             config.compiled)
                if stage == active_set.RELAXED_VELOCITY:
                    lo_c, hi_c = lo_p, hi_p
            elif config.compiled:
                dq = self._compiled_step(q, sw, hard_rows, eps, diag, lo_q, hi_q, active_floors, config.release_bounds)
            else:
                dq = self._reference_step(q, sw, hard_rows, eps, diag, lo_q, hi_q, active_floors,
                                          config.release_bounds)
            if config.max_step < math.inf:
                biggest = float(np.max(np.abs(dq[6:][free_j]), initial=0.0))
                if biggest > config.max_step:
                    dq *= config.max_step / biggest
            if search is not None:
                q = search.advance(q, dq, lo_c, hi_c, config.held_line_search, config.held_tolerance, self._moved)
            else:
                q = self._moved(q, dq, lo_c, hi_c)
            steps += 1
        raising = self._raising
        if raising:  # where the joint bounds kept a point below the floor, the whole robot rises
            pin.framesForwardKinematics(kin.model, kin.data, q)
            lowest = raising[0].lowest(kin)
            for c in raising[1:]:
                lowest = min(lowest, c.lowest(kin))  # min()'s choice among equal values: the first
            if lowest < 0.0:
                q[2] -= lowest
        kept = tuple(e.copy() for _, _, e in self._views) if residuals else ()
        return IKResult(q=q, steps=steps, error=error, residuals=kept)

    @property
    def held_stats(self) -> NDArray[np.int64]:
        """The held line search's counts (:data:`.held_search.STATS`: steps searched, shrunk, refused), over every
        solve of this problem with ``IKConfig.held_line_search`` (zeros, read-only, before one)."""
        return self._held.stats if self._held is not None else _NO_HELD_STATS

    def _held_search(self, halvings: int, hard_rows: NDArray[np.intp], share: held_search.StepShare
                     ) -> held_search.HeldSearch | None:
        """The line search laid out on this solve's hard tasks, its correction sharing the step's problem
        (``share``), or None (off, or no hard stacked task)."""
        if not halvings or not hard_rows.size:
            return None
        if self._held is None:
            self._held = held_search.HeldSearch(self.kin)
        self._held.frozen[:] = self.fixed
        return self._held if self._held.start([t for t in self._stacked if t.hard], share) else None

    def _moved(self, q: Vec, dq: Vec, lo_c: Vec, hi_c: Vec) -> Vec:
        """``q ⊕ dq`` with the free joints clipped into ``[lo_c, hi_c]`` (a new array): each step of :meth:`solve`."""
        q = pin.integrate(self.kin.model, q, dq)
        free_j = self._free_j
        if self._all_free:  # np.clip's arithmetic, without its wrapper
            joints = q[7:]
            np.minimum(np.maximum(joints, lo_c, out=joints), hi_c, out=joints)
        else:
            q[7:][free_j] = np.clip(q[7:][free_j], lo_c[free_j], hi_c[free_j])
        return q

    def stacked_weights(self) -> Vec:
        """(M,) the stacked (non-diagonal) tasks' row weights, in the tasks' order, as one array the tasks keep
        theirs in (:meth:`.tasks.Task.share_weight`; a task given an array of its own since, or shared by another
        problem, is shared anew): writing into it sets the tasks' weights, unchecked, until another problem with
        these tasks solves (e.g. :meth:`pipeline.robot.ik.frame_ik.FrameIK.solve` fills a frame's at once)."""
        if weights_set() != self._weights_seen:  # a task's weight array can have changed only since then
            for t, view in zip(self._stacked, self._weight_views, strict=True):
                if t.weight is not view:
                    t.share_weight(view)
            self._weights_seen = weights_set()
        return self._weights

    @property
    def stacked(self) -> list[Task]:
        """The stacked tasks, in their order (the rows of :meth:`stacked_weights`)."""
        return self._stacked

    def _hard_layout(self) -> tuple[NDArray[np.bool_], NDArray[np.intp], Vec]:
        """(M,) which stacked rows are hard, their indices and their softening, as the tasks are set now (kept
        while the hard flags stay the same and no task's softening is set)."""
        stacked = self._stacked
        flags = tuple(map(_HARD, stacked))
        key = (softenings_set(), flags)
        kept = self._hard_cache.get(key)
        if kept is not None:
            return kept
        hard = np.repeat(flags, self._dims).astype(bool) if stacked else np.zeros(0, dtype=bool)
        eps = np.concatenate([t.softening for t in stacked])[hard] if stacked else np.zeros(0)
        if len(self._hard_cache) > 64 or any(k[0] != key[0] for k in self._hard_cache):
            self._hard_cache.clear()
        self._hard_cache[key] = layout = (hard, np.flatnonzero(hard), eps)
        return layout

    def _diagonal_terms(self) -> _Diagonal:
        """The regularisation tasks as the solve uses them (their weights as of now; which of them are soft, pull
        and are hard is laid out once per set of hard flags; the terms are kept while no flag, weight or softening
        is set anywhere: :func:`.tasks.weights_set`, :func:`.tasks.softenings_set`)."""
        diagonal = self._diagonal
        flags = tuple(t.hard for t, _ in diagonal)
        key = (flags, weights_set(), softenings_set())
        if self._diag_kept is not None and self._diag_kept[0] == key:
            return self._diag_kept[1]
        plan = self._diag_plans.get(flags)
        if plan is None:  # Damping's residual is 0: no gradient term
            pulling = np.array([k for k, (t, _) in enumerate(diagonal) if not t.hard and type(t) is not Damping],
                               dtype=np.intp)
            plan = ([t for t, _ in diagonal if not t.hard], [diagonal[k] for k in pulling.tolist()], pulling,
                    [(t, e) for t, e in diagonal if t.hard])
            self._diag_plans[flags] = plan
        soft, pulling_tasks, pulling, hard_tasks = plan
        diag_w = np.zeros(self.nv)
        for t in soft:
            diag_w += t.weight  # in the tasks' order, as the sum it replaces
        pulls = [(t.weight, e) for t, e in pulling_tasks]
        hard = [(np.flatnonzero(t.weight > 0), t.softening, e) for t, e in hard_tasks]
        pull_w = np.array([w for w, _ in pulls]) if pulls else np.zeros((0, self.nv))
        terms = _Diagonal(diag_w, pulls, hard, pull_w, pulling)
        self._diag_kept = (key, terms)
        return terms

    def _joint_box(self) -> tuple[Vec, Vec]:
        """(n,) the intersection of every box, in order: a box that misses the ones before it only pins to their
        nearest edge; unbounded on frozen joints (each intersection compiled: :func:`.constraints.intersect_box`)."""
        lo_q, hi_q = self._unbounded[0].copy(), self._unbounded[1].copy()
        for c in self._boxes:
            intersect_box(lo_q, hi_q, *c.box())
        if not self._all_free:
            lo_q[~self._free_j], hi_q[~self._free_j] = -np.inf, np.inf
        return lo_q, hi_q

    def _position_box(self) -> tuple[Vec, Vec]:
        """(n,) the joint position limits alone (the :class:`.constraints.JointBounds`), unbounded on frozen joints:
        the box an exact step relaxes to."""
        lo_q, hi_q = np.full(self.nv - 6, -np.inf), np.full(self.nv - 6, np.inf)
        for c in self._positions:
            intersect_box(lo_q, hi_q, *c.box())
        if not self._all_free:
            lo_q[~self._free_j], hi_q[~self._free_j] = -np.inf, np.inf
        return lo_q, hi_q

    def _exact_step(self, q: Vec, sw: Vec, hard_rows: NDArray[np.intp], eps: Vec, diag: _Diagonal, lo_q: Vec,
                    hi_q: Vec, lo_p: Vec, hi_p: Vec, floors: list[FloorPoints], compiled: bool) -> tuple[Vec, int]:
        """One step by :mod:`.active_set` (numpy) or :mod:`.compiled_active_set`: (dq, the stage it ended at)."""
        c_rows, c_z = self._floor_rows(floors) if floors else self._no_floor
        if compiled:
            extra = self._hard_diagonal_rows(diag)
            dq, stage = compiled_active_set.step(
                self._jac, self._err, sw, hard_rows, eps, self._weights[hard_rows], diag.weight, diag.pull_w,
                self._diag_err, diag.pull_index, *extra, lo_q, hi_q, lo_p, hi_p, q, self.fixed, self.side, c_rows, c_z,
                self.exact_stats)
            return dq, int(stage)
        h, g, con, rhs, e_con = self._reference_system(sw, hard_rows, eps, diag)
        lo, hi, lo_pos, hi_pos = (np.full(self.nv, -np.inf), np.full(self.nv, np.inf), np.full(self.nv, -np.inf),
                                  np.full(self.nv, np.inf))
        lo[6:], hi[6:], lo_pos[6:], hi_pos[6:] = lo_q - q[7:], hi_q - q[7:], lo_p - q[7:], hi_p - q[7:]
        w = np.r_[self._weights[hard_rows], np.zeros(len(rhs) - len(hard_rows))]  # the hard diagonal tasks': kept
        relaxed = np.where(w > 0, np.maximum(e_con, 1.0 / np.where(w > 0, w, 1.0)), e_con)
        return active_set.exact_step(h, g, con, rhs, e_con, relaxed, lo, hi, lo_pos, hi_pos, self.fixed,
                                     self.side, c_rows, c_z, self.exact_stats)

    def _hard_diagonal_rows(self, diag: _Diagonal) -> tuple[Vec, Vec, Vec]:
        """The hard diagonal tasks' rows for a compiled step: (K, nv) unit rows of their variables, (K,) their
        errors and (K,) their softenings; empty without any."""
        if not diag.hard:
            return self._no_extra
        eye = np.eye(self.nv)
        return (np.concatenate([eye[sel] for sel, _, _ in diag.hard]),
                np.concatenate([e[sel] for sel, _, e in diag.hard]),
                np.concatenate([soft[sel] for sel, soft, _ in diag.hard]))

    def _floor_rows(self, floors: list[FloorPoints]) -> tuple[Vec, Vec]:
        """The active floor points' (C, nv) height rows and (C,) heights, stacked (into arrays kept per set of
        active floors: the step reads them before the next call)."""
        key = tuple(id(c) for c in floors)
        kept = self._floor_buffers.get(key)
        if kept is None:
            sizes = np.cumsum([0, *(len(c.offsets) for c in floors)])
            rows, z = np.empty((int(sizes[-1]), self.nv)), np.empty(int(sizes[-1]))
            kept = (rows, z, [(c, rows[a:b], z[a:b]) for c, a, b in zip(floors, sizes[:-1], sizes[1:], strict=True)])
            self._floor_buffers[key] = kept
        for c, r, z in kept[2]:
            c.rows_into(self.kin, r, z)
        return kept[0], kept[1]

    def _compiled_step(self, q: Vec, sw: Vec, hard_rows: NDArray[np.intp], eps: Vec, diag: _Diagonal, lo_q: Vec,
                       hi_q: Vec, floors: list[FloorPoints], release: bool) -> Vec:
        """One step by :func:`pipeline.robot.ik.compiled_step.step`."""
        extra = self._hard_diagonal_rows(diag)
        c_rows, c_z = self._floor_rows(floors) if floors else self._no_floor
        return compiled_step.step(self._jac, self._err, sw, hard_rows, eps, diag.weight, diag.pull_w, self._diag_err,
                                  diag.pull_index, *extra, lo_q, hi_q, q, self.fixed, release, c_rows, c_z, self.stats)

    def _reference_step(self, q: Vec, sw: Vec, hard_rows: NDArray[np.intp], eps: Vec, diag: _Diagonal, lo_q: Vec,
                        hi_q: Vec, floors: list[FloorPoints], release: bool) -> Vec:
        """One step in numpy (:mod:`.box`), as before issue #24."""
        nv, fixed = self.nv, self.fixed
        h, g, con, rhs, e_con = self._reference_system(sw, hard_rows, eps, diag)
        lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
        np.subtract(lo_q, q[7:], out=lo[6:])
        np.subtract(hi_q, q[7:], out=hi[6:])
        dq = box.box_solve(h, g, con, rhs, lo, hi, e_con, fixed, release=release)
        if floors:
            c_rows, c_z = self._floor_rows(floors)
            dq = box.floor_passes(c_rows, c_z, dq, h, g, con, rhs, lo, hi, e_con, fixed, release)
        return dq


    def _reference_system(self, sw: Vec, hard_rows: NDArray[np.intp], eps: Vec, diag: _Diagonal
                          ) -> tuple[Vec, Vec, Vec, Vec, Vec]:
        """The step's normal equations ``h``, ``g`` (in the problem's own arrays) and hard rows ``con dq = rhs``
        softened by ``e_con``, in numpy."""
        nv, jac, err = self.nv, self._jac, self._err
        js, h, g, ew = self._js, self._h, self._g, self._ew
        np.multiply(jac, sw[:, None], out=js)  # the normal equations, in the problem's own arrays
        np.matmul(js.T, js, out=h)
        np.multiply(err, sw, out=ew)
        np.matmul(js.T, ew, out=g)
        self._h_diag += diag.weight
        for w, e in diag.pulls:
            g += w * e
        con, rhs, e_con = jac[hard_rows], err[hard_rows], eps
        if diag.hard:
            con = np.concatenate([con, *[np.eye(nv)[sel] for sel, _, _ in diag.hard]])
            rhs = np.concatenate([rhs, *[e[sel] for sel, _, e in diag.hard]])
            e_con = np.concatenate([e_con, *[soft[sel] for sel, soft, _ in diag.hard]])
        return h, g, con, rhs, e_con


def solve(kin: Kinematics, q: Vec, tasks: Sequence[Task], constraints: Sequence[Constraint] = (),
          config: IKConfig = IKConfig(), frozen: NDArray[np.bool_] | None = None) -> IKResult:
    """Start at ``q`` (nq) and step towards the ``tasks`` under the ``constraints`` (module docstring);
    ``frozen`` (nv,) bool marks velocity variables that keep their value. One :class:`IKProblem`, solved once."""
    return IKProblem(kin, tasks, constraints, frozen).solve(q, config)


def _rows_plan(kin: Kinematics, stacked: list[Task], jac: Vec, err: Vec, bounds: NDArray[np.int_],
               live: NDArray[np.intp]) -> tuple[list[PointRows | OrientationRows], list[tuple[Task, Vec, Vec]]]:
    """Runs of consecutive FramePosition / FrameOrientation tasks as one :mod:`.frame_rows` group each (their
    rows are contiguous; their frame ids read from ``live``, a solve's), every other stacked task on its own (its
    :meth:`Task.compute`)."""
    groups: list[PointRows | OrientationRows] = []
    single: list[tuple[Task, Vec, Vec]] = []
    k = 0
    while k < len(stacked):
        end = k + 1
        kind = type(stacked[k])
        if batched(stacked[k]):
            while end < len(stacked) and type(stacked[end]) is kind:
                end += 1
            rows = slice(int(bounds[k]), int(bounds[end]))
            run = stacked[k:end]
            groups.append(PointRows(kin, run, jac[rows], err[rows], live[k:end])  # type: ignore[arg-type]
                          if kind is FramePosition else
                          OrientationRows(kin, run, jac[rows], err[rows], live[k:end]))  # type: ignore[arg-type]
        else:
            single.append((stacked[k], jac[bounds[k]:bounds[k + 1]], err[bounds[k]:bounds[k + 1]]))
        k = end
    return groups, single


_HARD = attrgetter("hard")
_NO_HELD_STATS = np.zeros(held_search.STATS, dtype=np.int64)
_NO_HELD_STATS.flags.writeable = False  # a problem's counts before any held line search: zeros, shared

_DiagonalPlan = tuple[list[Task], list[tuple[Task, Vec]], NDArray[np.intp], list[tuple[Task, Vec]]]
"""The diagonal tasks that are soft, those that pull (soft, not Damping) with their residual rows and their
indices, and the hard ones with theirs."""


@dataclass
class _Diagonal:
    """The regularisation (diagonal) tasks of one solve."""

    weight: Vec
    """(nv,) the soft ones' weights summed, in the tasks' order."""
    pulls: list[tuple[Vec, Vec]]
    """(weight, residual) of each soft one with a gradient term (all but Damping)."""
    hard: list[tuple[NDArray[np.intp], Vec, Vec]]
    """(variables, softening, residual) of each hard one."""
    pull_w: Vec
    """(K, nv) the pulls' weights stacked."""
    pull_index: NDArray[np.intp]
    """(K,) the pulls' rows of the problem's array of diagonal residuals."""
