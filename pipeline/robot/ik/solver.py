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
equality rows and the step solved again (at most 3 passes). The step is scaled so that no joint moves more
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

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg.lapack import dgesv as _gesv

from pipeline.errors import InputError
from pipeline.robot.ik.constraints import AccelerationBounds, FloorPoints, JointBounds, VelocityBounds
from pipeline.robot.ik.frame_rows import OrientationRows, PointRows, batched
from pipeline.robot.ik.tasks import Damping, FramePosition, Kinematics, Task

Vec = NDArray[np.float64]
Constraint = JointBounds | VelocityBounds | AccelerationBounds | FloorPoints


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
    release_bounds: bool = False
    """Let :func:`box_solve` release a bound whose multiplier pulls its variable back inside the box (a primal
    active set; see there): the per-frame retarget, whose steps overshoot its velocity box far."""

    def __post_init__(self) -> None:
        if self.iterations < 0 or not (self.tolerance is None or self.tolerance >= 0) or not self.max_step > 0:
            raise InputError(f"IKConfig: iterations = {self.iterations} must be >= 0, tolerance = {self.tolerance} "
                             f">= 0 and max_step = {self.max_step} rad > 0")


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
        self._jac, self._err = np.empty((int(bounds[-1]), nv)), np.empty(int(bounds[-1]))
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
        self._groups, self._single = _rows_plan(kin, self._stacked, self._jac, self._err, bounds)
        self._js, self._ew = np.empty_like(self._jac), np.empty_like(self._err)  # the normal equations' arrays
        self._h, self._g = np.empty((nv, nv)), np.empty(nv)
        self._h_diag = self._h.reshape(-1)[:: nv + 1]  # a view: h's diagonal
        self._single += [(t, j, e) for t, j, e in self._views if t.diagonal]
        self.fixed = np.zeros(nv, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)
        self._free_j = ~self.fixed[6:]
        self._all_free = bool(self._free_j.all())
        self._boxes = [c for c in constraints if not isinstance(c, FloorPoints)]
        self._floors = [c for c in constraints if isinstance(c, FloorPoints)]

    def solve(self, q: Vec, config: IKConfig = IKConfig(), residuals: bool = True) -> IKResult:
        """Start at ``q`` (nq) and step towards the tasks under the constraints (module docstring);
        ``residuals=False`` leaves :attr:`IKResult.residuals` empty (no copies, for a solve per frame)."""
        nv, kin, jac, err, fixed, free_j = self.nv, self.kin, self._jac, self._err, self.fixed, self._free_j
        stacked = self._stacked
        hard = np.repeat([t.hard for t in stacked], self._dims).astype(bool)
        sw = np.sqrt(np.concatenate([t.weight for t in stacked])) * ~hard if stacked else np.zeros(0)  # 0: hard
        eps = np.concatenate([t.softening for t in stacked])[hard] if stacked else np.zeros(0)
        hard_rows = np.flatnonzero(hard)
        tol = config.tolerance
        converging = np.repeat([t.converge for t in stacked], self._dims).astype(bool) if tol is not None else hard
        diag_w = np.zeros(nv)
        soft_diag = [(t.weight, e) for t, e in self._diagonal if not t.hard]
        pulls = [(t.weight, e) for t, e in self._diagonal  # Damping's residual is 0: its gradient term is nothing
                 if not t.hard and type(t) is not Damping]
        hard_diag = [(np.flatnonzero(t.weight > 0), t.softening, e) for t, e in self._diagonal if t.hard]
        for w, _ in soft_diag:
            diag_w = diag_w + w
        converging_diag = [e for t, e in self._diagonal if t.converge]
        lo_q, hi_q = np.full(nv - 6, -np.inf), np.full(nv - 6, np.inf)
        for c in self._boxes:  # in order: a box that misses the ones before it only pins to their nearest edge
            lo_c, hi_c = c.box()
            lo_n, hi_n = np.maximum(lo_q, lo_c), np.minimum(hi_q, hi_c)
            empty = lo_n > hi_n
            if empty.any():
                edge = np.where(lo_c > hi_q, hi_q, lo_q)
                lo_n[empty] = hi_n[empty] = edge[empty]
            lo_q, hi_q = lo_n, hi_n
        if not self._all_free:
            lo_q[~free_j], hi_q[~free_j] = -np.inf, np.inf
        lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
        q = np.array(q, dtype=float)
        error, steps = math.nan, 0
        groups, single = self._groups, self._single
        js, h, g, ew, sw_col, h_diag = self._js, self._h, self._g, self._ew, sw[:, None], self._h_diag
        active_floors = [c for c in self._floors if c.active]
        for group in groups:
            group.load_targets()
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
            np.multiply(jac, sw_col, out=js)  # the normal equations, in the problem's own arrays
            np.matmul(js.T, js, out=h)
            np.multiply(err, sw, out=ew)
            np.matmul(js.T, ew, out=g)
            h_diag += diag_w
            for w, e in pulls:
                g += w * e
            con, rhs, e_con = jac[hard_rows], err[hard_rows], eps
            if hard_diag:
                con = np.concatenate([con, *[np.eye(nv)[sel] for sel, _, _ in hard_diag]])
                rhs = np.concatenate([rhs, *[e[sel] for sel, _, e in hard_diag]])
                e_con = np.concatenate([e_con, *[soft[sel] for sel, soft, _ in hard_diag]])
            np.subtract(lo_q, q[7:], out=lo[6:])
            np.subtract(hi_q, q[7:], out=hi[6:])
            dq = box_solve(h, g, con, rhs, lo, hi, e_con, fixed, release=config.release_bounds)
            if active_floors:
                dq = _floor_step(kin, active_floors, dq, h, g, con, rhs, lo, hi, e_con, fixed, config.release_bounds)
            if config.max_step < math.inf:
                biggest = float(np.max(np.abs(dq[6:][free_j]), initial=0.0))
                if biggest > config.max_step:
                    dq *= config.max_step / biggest
            q = pin.integrate(kin.model, q, dq)
            if self._all_free:
                np.clip(q[7:], lo_q, hi_q, out=q[7:])
            else:
                q[7:][free_j] = np.clip(q[7:][free_j], lo_q[free_j], hi_q[free_j])
            steps += 1
        raising = [c for c in self._floors if c.raise_base]
        if raising:  # where the joint bounds kept a point below the floor, the whole robot rises
            pin.framesForwardKinematics(kin.model, kin.data, q)
            lowest = min(c.lowest(kin) for c in raising)
            if lowest < 0.0:
                q[2] -= lowest
        kept = tuple(e.copy() for _, _, e in self._views) if residuals else ()
        return IKResult(q=q, steps=steps, error=error, residuals=kept)


def solve(kin: Kinematics, q: Vec, tasks: Sequence[Task], constraints: Sequence[Constraint] = (),
          config: IKConfig = IKConfig(), frozen: NDArray[np.bool_] | None = None) -> IKResult:
    """Start at ``q`` (nq) and step towards the ``tasks`` under the ``constraints`` (module docstring);
    ``frozen`` (nv,) bool marks velocity variables that keep their value. One :class:`IKProblem`, solved once."""
    return IKProblem(kin, tasks, constraints, frozen).solve(q, config)


def _rows_plan(kin: Kinematics, stacked: list[Task], jac: Vec, err: Vec, bounds: NDArray[np.int_]
               ) -> tuple[list[PointRows | OrientationRows], list[tuple[Task, Vec, Vec]]]:
    """Runs of consecutive FramePosition / FrameOrientation tasks as one :mod:`.frame_rows` group each (their
    rows are contiguous), every other stacked task on its own (its :meth:`Task.compute`)."""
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
            groups.append(PointRows(kin, run, jac[rows], err[rows]) if kind is FramePosition  # type: ignore[arg-type]
                          else OrientationRows(kin, run, jac[rows], err[rows]))  # type: ignore[arg-type]
        else:
            single.append((stacked[k], jac[bounds[k]:bounds[k + 1]], err[bounds[k]:bounds[k + 1]]))
        k = end
    return groups, single


def _floor_step(kin: Kinematics, floors: list[FloorPoints], dq: Vec, h: Vec, g: Vec, con: Vec, rhs: Vec,
                lo: Vec, hi: Vec, eps: Vec, fixed: NDArray[np.bool_], release: bool = False) -> Vec:
    """``dq`` re-solved with the floor points it would take below z = 0 held there (active set, 3 passes)."""
    active_floors = [c.rows(kin) for c in floors if c.active]
    if not active_floors:
        return dq
    if len(active_floors) == 1:
        c_rows, c_z = active_floors[0]
        return _floor_passes(c_rows, c_z, dq, h, g, con, rhs, lo, hi, eps, fixed, release)
    c_rows = np.concatenate([r for r, _ in active_floors])
    c_z = np.concatenate([z for _, z in active_floors])
    return _floor_passes(c_rows, c_z, dq, h, g, con, rhs, lo, hi, eps, fixed, release)


def _floor_passes(c_rows: Vec, c_z: Vec, dq: Vec, h: Vec, g: Vec, con: Vec, rhs: Vec, lo: Vec, hi: Vec, eps: Vec,
                  fixed: NDArray[np.bool_], release: bool = False) -> Vec:
    active = np.zeros(len(c_z), dtype=bool)
    for _ in range(3):
        low = (c_z + c_rows @ dq < -1e-9) & ~active
        if not low.any():
            break
        active |= low
        dq = box_solve(h, g, np.vstack((con, c_rows[active])), np.concatenate((rhs, -c_z[active])), lo, hi,
                       np.concatenate((eps, np.full(int(active.sum()), 1e-10))), fixed, release=release)
    return dq


def _lapack_solve(a: Vec, b: Vec) -> Vec:
    """LAPACK gesv without numpy's per-call overhead (small dense systems, called per frame)."""
    _, _, x, info = _gesv(a, b)
    if info != 0:
        return np.asarray(np.linalg.lstsq(a, b, rcond=None)[0])
    return np.asarray(x)


def box_solve(h: Vec, g: Vec, c: Vec, d: Vec, lo: Vec, hi: Vec, eps: Vec, frozen: NDArray[np.bool_] | None = None,
              passes: int = 12, release: bool = False) -> Vec:
    """min ½dqᵀh dq − gᵀdq  s.t.  c dq = d (softened by ``eps``),  lo ≤ dq ≤ hi,  dq[frozen] = 0 (active set).

    Variables that leave the box are fixed at the bound by replacing their KKT row and column with the
    identity (the system keeps its size, so no re-indexing per pass). Without ``release``, bounds are only
    added, never released: the step is feasible and optimal over the variables left free, and the exact bounded
    optimum where the bounds the step crosses are the optimum's active ones (nearly decoupled variables;
    tests/robot/test_ik.py). Where the unconstrained step overshoots the box far, it is not: the bounds it
    crosses are not the optimum's, and with equality rows the variables left free may not even meet them (a
    retarget's two soles held in stance: the step broke them by 3 mm and the next frame swung back, every joint
    flipping between ± its velocity bound). With ``release``, each pass also frees the fixed variables whose
    multiplier says the cost (with the equality rows' multipliers) would pull them back inside the box (a
    primal active set); the passes end at a step that meets both tests or after ``passes`` passes.
    """
    n, m = len(g), len(d)
    kkt = np.empty((n + m, n + m))
    kkt[:n, :n] = h
    kkt[:n, n:] = c.T
    kkt[n:, :n] = c
    kkt[n:, n:] = -np.diag(eps)
    rhs = np.concatenate((g, d))
    lo_t, hi_t = lo - 1e-12, hi + 1e-12
    value = np.zeros(n + m)
    x: Vec | None = None
    if frozen is None or not frozen.any():
        fixed = None
        dq = _lapack_solve(kkt, rhs)[:n]
    else:
        fixed = np.zeros(n + m, dtype=bool)
        fixed[:n] = frozen
        x = _fixed_solve(kkt, rhs, fixed, value)
        dq = x[:n]
    for _ in range(passes - 1):
        below, above = dq < lo_t, dq > hi_t
        out = below | above
        if not out.any():
            break
        if fixed is None:
            fixed = np.zeros(n + m, dtype=bool)
        idx = np.flatnonzero(out)
        value[idx] = np.where(below[idx], lo[idx], hi[idx])
        fixed[idx] = True
        x = _fixed_solve(kkt, rhs, fixed, value)
        dq = x[:n]
    if release and m and fixed is not None and x is not None:
        better = _release_passes(kkt, rhs, x, fixed.copy(), value.copy(), lo, hi, frozen, passes)
        if better is not None:
            return better
    below, above = dq < lo_t, dq > hi_t
    if not (below.any() or above.any()):
        return dq
    return np.asarray(np.clip(dq, lo, hi))


def _release_passes(kkt: Vec, rhs: Vec, x: Vec, fixed: NDArray[np.bool_], value: Vec, lo: Vec, hi: Vec,
                    frozen: NDArray[np.bool_] | None, passes: int) -> Vec | None:
    """From :func:`box_solve`'s solution ``x`` with its ``fixed`` variables: each pass frees every fixed variable
    whose multiplier pulls it back inside the box and fixes every free one that left it, then solves again. The
    step once neither happens (it then meets the optimum's conditions: stationary in the free variables, every
    multiplier of the right sign), None if ``passes`` passes do not get there (the last pass only checks) or the
    passes come back to a bound set they had (each pass depends only on it: they cycle)."""
    n = len(lo)
    lo_t, hi_t = lo - 1e-12, hi + 1e-12
    seen: set[bytes] = set()
    for k in range(passes):
        dq = x[:n]
        below, above = dq < lo_t, dq > hi_t
        out = below | above
        wrong = _wrong_sign(kkt, rhs, x, fixed, value, hi, frozen)
        if not out.any() and not wrong.any():
            return dq
        if k == passes - 1:  # the next solve would go unchecked
            return None
        idx = np.flatnonzero(out)
        value[idx] = np.where(below[idx], lo[idx], hi[idx])
        fixed[idx] = True
        fixed[:n][wrong] = False
        state = fixed.tobytes() + value.tobytes()
        if state in seen:  # each pass depends only on the bound set: one met again repeats, it never settles
            return None
        seen.add(state)
        x = _fixed_solve(kkt, rhs, fixed, value)
    return None


def _wrong_sign(kkt: Vec, rhs: Vec, x: Vec, fixed: NDArray[np.bool_], value: Vec, hi: Vec,
                frozen: NDArray[np.bool_] | None) -> NDArray[np.bool_]:
    """(n,) the variables fixed at a bound (not ``frozen``) whose multiplier has the wrong sign: the KKT row's
    residual ``g − (h dq + cᵀν)`` at ``x = (dq, ν)`` points into the box."""
    n = len(hi)
    held = fixed[:n] if frozen is None else fixed[:n] & ~frozen
    pull = rhs[:n] - kkt[:n] @ x  # > 0: the cost falls as the variable grows
    inward = np.where(value[:n] >= hi, -pull, pull)
    return np.asarray(held & (inward > 1e-9 * (1.0 + np.abs(pull).max())))


def _fixed_solve(kkt: Vec, rhs: Vec, fixed: NDArray[np.bool_], value: Vec) -> Vec:
    """The KKT system with the ``fixed`` variables held at ``value``: their rows and columns replaced by the
    identity, their known terms moved to the right-hand side."""
    idx = np.flatnonzero(fixed)
    held = value[idx]
    k = np.array(kkt, order="F")  # a copy, in LAPACK's order: gesv then factors it in place
    r = rhs - kkt[:, idx] @ held
    k[idx, :] = 0.0
    k[:, idx] = 0.0
    k[idx, idx] = 1.0
    r[idx] = held
    _, _, x, info = _gesv(k, r, overwrite_a=1)
    if info != 0:  # as _lapack_solve: least squares on the system (k now holds gesv's factors)
        k = kkt.copy()
        k[idx, :] = 0.0
        k[:, idx] = 0.0
        k[idx, idx] = 1.0
        return np.asarray(np.linalg.lstsq(k, r, rcond=None)[0])
    return np.asarray(x)
