"""The exact box / equality step of :mod:`pipeline.robot.ik.active_set` compiled with numba: the same primal active
set, warm start, relaxation order and floor passes, decision for decision, on the KKT systems of
:func:`pipeline.robot.ik.compiled_step._fixed_solve` (which eliminates only the free variables: the same pivots as
the reference's LAPACK solve, so the two agree to rounding; tests/robot/test_ik_active_set.py). ``stats`` has
:data:`STATS` entries (its first, the KKT solves, is compiled_step's ``SOLVES``). The reference imports its
constants from here. numba freezes a compiled function's globals and keys its disk cache on this file only, so what
the compiled code here uses from :mod:`.compiled_step` (its kernels, ``SOLVES``, the floor passes' constants) is
stated by hash below, and tests/test_numba_cache_depends.py fails when that file changes until the line is updated
(which invalidates this file's cache)."""

# numba-cache-depends: pipeline/robot/ik/compiled_step.py sha256=130b0cd1a6b13dd1

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pipeline.robot.ik.compiled_step import (
    FLOOR_PASSES,
    FLOOR_SOFTENING,
    SOLVES,
    _fixed_solve,
    kkt_system,
    mark_low_points,
    normal_equations,
)

Vec = NDArray[np.float64]
Mask = NDArray[np.bool_]
Side = NDArray[np.int8]
STATS = 6
"""Entries of a ``stats`` array: KKT solves, steps, working-set changes, capped solves, steps whose velocity bound
was relaxed, steps whose hard rows were relaxed."""
STEPS, CHANGES, CAPPED, VELOCITY_RELAXED, PINS_RELAXED = range(SOLVES + 1, STATS)
MAX_CHANGES = 8
"""Working-set changes per variable (and 8 more) before a solve stops at the iterate it reached."""
HELD = 1e-6
"""[m or rad] A hard row counts as held when the solved step's residual ``|C dq − d|`` is at most this."""
FULL, RELAXED_VELOCITY, RELAXED_PINS = 0, 1, 2
"""The stage a step ended at (:func:`exact_step`)."""
WIDEN = (2.0, 4.0, 8.0)
"""The relaxation's boxes in order: the velocity (and acceleration) box widened 2, 4 and 8 times about its centre
(within the joint position limits), each on the joints that move a hard row only. Not further: relaxed to the
position limits alone (``inf``), a touch-down led faster than the legs follow moved HOAP-2's ankle at 164 rad/s
(jump twist, time scale needed 33 from it) and G1's hip at 461 rad/s (karate)."""


@njit(cache=True)
def exact_box_solve(h: Vec, g: Vec, c: Vec, d: Vec, lo: Vec, hi: Vec, eps: Vec, frozen: Mask, side: Side, start: Vec,
                    stats: NDArray[np.int64]) -> Vec:  # pragma: no cover - compiled
    """:func:`pipeline.robot.ik.active_set.exact_box_solve`, compiled (``stats[SOLVES]`` counted by the solve)."""
    n, m = g.shape[0], d.shape[0]
    size = n + m
    kkt, rhs = kkt_system(h, g, c, d, eps)
    dq = start.copy()
    for j in range(n):  # the start's working set (active_set._start_side)
        if (side[j] < 0 and not np.isfinite(lo[j])) or (side[j] > 0 and not np.isfinite(hi[j])):
            side[j] = 0
        if side[j] == 0 and dq[j] <= lo[j]:
            side[j] = -1
        if side[j] == 0 and dq[j] >= hi[j]:
            side[j] = 1
        if frozen[j]:
            side[j] = 0
            dq[j] = 0.0
        elif side[j] < 0:
            dq[j] = lo[j]
        elif side[j] > 0:
            dq[j] = hi[j]
    fixed = np.zeros(size, dtype=np.bool_)
    value = np.zeros(size)
    ratio = np.empty(n)
    for _ in range(MAX_CHANGES * n + 8):
        for j in range(n):
            fixed[j] = frozen[j] or side[j] != 0
            value[j] = 0.0 if frozen[j] else (lo[j] if side[j] < 0 else (hi[j] if side[j] > 0 else 0.0))
        x = _fixed_solve(kkt, rhs, fixed, value, stats)
        alpha = np.inf
        for j in range(n):  # the step length (active_set._step_length)
            p = x[j] - dq[j]
            r = np.inf
            if not fixed[j]:
                if p < 0:
                    r = (lo[j] - dq[j]) / p
                elif p > 0:
                    r = (hi[j] - dq[j]) / p
                if not r >= 0:
                    r = 0.0
            ratio[j] = r
            alpha = min(alpha, r)
        if alpha < 1.0:
            for j in range(n):
                dq[j] += alpha * (x[j] - dq[j])
            _block(x, dq, ratio, alpha, lo, hi, side)
            stats[CHANGES] += 1
            continue
        dq = x[:n].copy()
        worst = _most_wrong(kkt, rhs, x, side, frozen)
        if worst < 0:
            return dq
        side[worst] = 0
        stats[CHANGES] += 1
    stats[CAPPED] += 1
    return dq


@njit(cache=True)
def _block(x: Vec, dq: Vec, ratio: Vec, alpha: float, lo: Vec, hi: Vec, side: Side) -> None:  # pragma: no cover
    """The variables whose bound the step of length ``alpha`` meets join the working set, on their bound."""
    for j in range(dq.shape[0]):
        if ratio[j] <= alpha + 1e-12:
            if x[j] < dq[j]:
                side[j], dq[j] = -1, lo[j]
            else:
                side[j], dq[j] = 1, hi[j]


@njit(cache=True)
def _most_wrong(kkt: Vec, rhs: Vec, x: Vec, side: Side, frozen: Mask) -> int:  # pragma: no cover - compiled
    """:func:`pipeline.robot.ik.active_set._most_wrong`: the working-set variable whose multiplier points furthest
    into the box beyond the 1e-9 relative cut, −1 if none."""
    n, size = side.shape[0], x.shape[0]
    biggest, best, worst = 0.0, -np.inf, -1
    inward = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(size):
            s += kkt[i, j] * x[j]
        pull = rhs[i] - s
        biggest = max(biggest, abs(pull))
        inward[i] = -pull if side[i] > 0 else pull
    for i in range(n):
        if side[i] != 0 and not frozen[i] and inward[i] > best:
            best, worst = inward[i], i
    return worst if worst >= 0 and best > 1e-9 * (1.0 + biggest) else -1


@njit(cache=True)
def held(c: Vec, d: Vec, dq: Vec) -> bool:  # pragma: no cover - compiled
    """Whether every hard row's residual ``|c dq − d|`` is at most :data:`HELD`."""
    for r in range(d.shape[0]):
        s = 0.0
        for j in range(dq.shape[0]):
            s += c[r, j] * dq[j]
        if abs(s - d[r]) > HELD:
            return False
    return True


@njit(cache=True)
def _relaxing(h: Vec, g: Vec, c: Vec, d: Vec, eps: Vec, eps_relaxed: Vec, lo: Vec, hi: Vec, lo_pos: Vec,
              hi_pos: Vec, frozen: Mask, side: Side,
              stats: NDArray[np.int64]) -> tuple[Vec, int]:  # pragma: no cover - compiled
    """:func:`pipeline.robot.ik.active_set._relaxing`, compiled."""
    n = g.shape[0]
    start = np.minimum(np.maximum(np.zeros(n), lo), hi)
    dq = exact_box_solve(h, g, c, d, lo, hi, eps, frozen, side, start, stats)
    if held(c, d, dq):
        return dq, FULL
    moves = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        for r in range(d.shape[0]):
            if c[r, j] != 0.0:
                moves[j] = True
                break
    wide = dq
    lo_w, hi_w = np.empty(n), np.empty(n)
    for factor in WIDEN:
        for j in range(n):  # active_set.widened
            lo_w[j], hi_w[j] = lo[j], hi[j]
            if moves[j]:
                if factor == np.inf:
                    lo_w[j], hi_w[j] = lo_pos[j], hi_pos[j]
                elif np.isfinite(lo[j]) and np.isfinite(hi[j]):
                    mid, half = 0.5 * (lo[j] + hi[j]), 0.5 * factor * (hi[j] - lo[j])
                    lo_w[j], hi_w[j] = max(mid - half, lo_pos[j]), min(mid + half, hi_pos[j])
        wide = exact_box_solve(h, g, c, d, lo_w, hi_w, eps, frozen, np.zeros(n, dtype=np.int8), wide, stats)
        if held(c, d, wide):
            return wide, RELAXED_VELOCITY
    return exact_box_solve(h, g, c, d, lo, hi, eps_relaxed, frozen, side.copy(), dq, stats), RELAXED_PINS


@njit(cache=True)
def exact_step(h: Vec, g: Vec, c: Vec, d: Vec, eps: Vec, eps_relaxed: Vec, lo: Vec, hi: Vec, lo_pos: Vec,
               hi_pos: Vec, frozen: Mask, side: Side, c_rows: Vec, c_z: Vec,
               stats: NDArray[np.int64]) -> tuple[Vec, int]:  # pragma: no cover
    """:func:`pipeline.robot.ik.active_set.exact_step`, compiled."""
    stats[STEPS] += 1
    dq, stage = _relaxing(h, g, c, d, eps, eps_relaxed, lo, hi, lo_pos, hi_pos, frozen, side, stats)
    points, nv, m = c_z.shape[0], dq.shape[0], d.shape[0]
    active = np.zeros(points, dtype=np.bool_)
    for _ in range(FLOOR_PASSES):
        if not mark_low_points(c_rows, c_z, dq, active):
            break
        rows = np.flatnonzero(active)
        k = rows.shape[0]
        c2, d2, eps2, relaxed2 = np.empty((m + k, nv)), np.empty(m + k), np.empty(m + k), np.empty(m + k)
        c2[:m], d2[:m], eps2[:m], relaxed2[:m] = c, d, eps, eps_relaxed
        for r in range(k):
            c2[m + r] = c_rows[rows[r]]
            d2[m + r] = -c_z[rows[r]]
            eps2[m + r] = relaxed2[m + r] = FLOOR_SOFTENING
        dq, stage = _relaxing(h, g, c2, d2, eps2, relaxed2, lo, hi, lo_pos, hi_pos, frozen, side, stats)
    if stage == RELAXED_VELOCITY:
        stats[VELOCITY_RELAXED] += 1
    elif stage == RELAXED_PINS:
        stats[PINS_RELAXED] += 1
    return dq, stage


@njit(cache=True)
def step(jac: Vec, err: Vec, sw: Vec, hard_rows: NDArray[np.intp], eps_hard: Vec, w_hard: Vec, diag_w: Vec, pull_w: Vec,
         diag_err: Vec, pull_index: NDArray[np.intp], extra_con: Vec, extra_rhs: Vec, extra_eps: Vec, lo_q: Vec,
         hi_q: Vec, lo_pos: Vec, hi_pos: Vec, q: Vec, frozen: Mask, side: Side, c_rows: Vec, c_z: Vec,
         stats: NDArray[np.int64]) -> tuple[Vec, int]:  # pragma: no cover - compiled
    """One Gauss–Newton step of :class:`pipeline.robot.ik.solver.IKProblem` with ``active_set="exact"``: the
    normal equations and hard rows of :func:`pipeline.robot.ik.compiled_step.step`, the joint boxes ``lo_q − q_j ≤
    dq_j ≤ hi_q − q_j`` (all constraints) and ``lo_pos − q_j ≤ dq_j ≤ hi_pos − q_j`` (position limits), the base
    free; (dq, the stage it ended at). ``w_hard``: the hard rows' task weights (their softening where they cannot
    hold: ``1 / w``; the hard diagonal tasks' kept)."""
    nv = jac.shape[1]
    h, g = normal_equations(jac, err, sw, diag_w, pull_w, diag_err, pull_index)
    k, e = hard_rows.shape[0], extra_rhs.shape[0]
    con, rhs, eps, relaxed = np.empty((k + e, nv)), np.empty(k + e), np.empty(k + e), np.empty(k + e)
    for r in range(k):
        con[r] = jac[hard_rows[r]]
        rhs[r] = err[hard_rows[r]]
        eps[r] = eps_hard[r]
        relaxed[r] = max(eps_hard[r], 1.0 / w_hard[r]) if w_hard[r] > 0 else eps_hard[r]
    con[k:], rhs[k:], eps[k:], relaxed[k:] = extra_con, extra_rhs, extra_eps, extra_eps
    lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
    lo_p, hi_p = np.full(nv, -np.inf), np.full(nv, np.inf)
    for j in range(6, nv):
        lo[j] = lo_q[j - 6] - q[j + 1]
        hi[j] = hi_q[j - 6] - q[j + 1]
        lo_p[j] = lo_pos[j - 6] - q[j + 1]
        hi_p[j] = hi_pos[j - 6] - q[j + 1]
    return exact_step(h, g, con, rhs, eps, relaxed, lo, hi, lo_p, hi_p, frozen, side, c_rows, c_z, stats)
