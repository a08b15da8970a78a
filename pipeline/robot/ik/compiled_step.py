"""One Gauss–Newton step's linear algebra compiled with numba (issue #24): the normal equations from the stacked
task rows, the box / equality KKT active set of :func:`pipeline.robot.ik.box.box_solve` (its passes, its
``release`` passes and their cycle test, on the same KKT systems) and the floor points' passes of
:func:`pipeline.robot.ik.box.floor_passes`, in one call per step instead of some hundred numpy calls.

The arithmetic is the numpy reference's except the order of the sums in the matrix products (BLAS blocks them its
own way) and the elimination: the reference factors the whole KKT matrix with the fixed variables' rows and
columns replaced by the identity (LAPACK gesv), this module eliminates only the free variables (partial pivoting,
unblocked), the same pivots on a smaller matrix. A step agrees with the reference to rounding;
tests/robot/test_ik_compiled.py checks them against each other on random problems and whole retargets. Functions
are compiled on first use and cached on disk (``cache=True``): the first call in a fresh environment costs seconds.

``stats`` (int64, :data:`STATS` entries) counts, over the calls that share it: KKT factorisations, box solves,
release passes that settled, and those that ended without settling (a bound set met again, or the passes ran out).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

Vec = NDArray[np.float64]
Mask = NDArray[np.bool_]
STATS = 4
"""Entries of a ``stats`` array: factorisations, box solves, release passes settled, release passes unsettled."""
SOLVES, BOXES, SETTLED, UNSETTLED = 0, 1, 2, 3
PASSES = 12
"""Active-set passes of one box solve (box_solve's default)."""
FLOOR_PASSES = 3
"""Floor-point passes of one step."""
FLOOR_SOFTENING = 1e-10
"""KKT softening of a floor point's row."""
_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True)
def _lu_solve(a: Vec, b: Vec) -> bool:  # pragma: no cover - compiled
    """``a x = b`` in place (``b`` becomes x, ``a`` its LU factors) by Gaussian elimination with partial pivoting,
    LAPACK's getf2 without the blocking; False (``b`` unfinished) where a pivot is exactly zero, as gesv's info."""
    n = a.shape[0]
    pivot_row = np.empty(n)
    for k in range(n):
        p, big = k, abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                p, big = i, abs(a[i, k])
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            b[k], b[p] = b[p], b[k]
        inv = 1.0 / a[k, k]
        rest = n - k - 1
        for j in range(rest):  # the pivot row's tail, apart: each row's update below is a loop from 0 over two
            pivot_row[j] = a[k, k + 1 + j]  # arrays, which LLVM vectorises (the same operations per element)
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f != 0.0:
                a[i, k] = f
                row = a[i, k + 1:]
                for j in range(rest):
                    row[j] -= f * pivot_row[j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]
    return True


@njit(cache=True)
def _fixed_solve(kkt: Vec, rhs: Vec, fixed: Mask, value: Vec, stats: NDArray[np.int64]) -> Vec:  # pragma: no cover
    """The KKT system with the ``fixed`` variables held at ``value``: the system of the others, their known terms
    moved to the right-hand side (the reference replaces the fixed rows and columns by the identity: the same
    elimination, without the fixed ones' rows). Least squares on the reference's system where it is singular
    (numpy's default cut-off)."""
    stats[SOLVES] += 1
    size = rhs.shape[0]
    free = np.flatnonzero(~fixed)
    held = np.flatnonzero(fixed)
    nf = free.shape[0]
    a = np.empty((nf, nf))
    b = np.empty(nf)
    for r in range(nf):
        i = free[r]
        s = 0.0
        for j in held:
            s += kkt[i, j] * value[j]
        b[r] = rhs[i] - s
        if nf == size:  # nothing held: the row as it is (a vectorised copy)
            a[r] = kkt[i]
        else:
            for c in range(nf):
                a[r, c] = kkt[i, free[c]]
    x = value.copy()
    if _lu_solve(a, b):
        for r in range(nf):
            x[free[r]] = b[r]
        return x
    k = kkt.copy()
    r_full = np.empty(size)
    for i in range(size):
        s = 0.0
        for j in held:
            s += kkt[i, j] * value[j]
        r_full[i] = rhs[i] - s
    for j in held:
        k[j, :] = 0.0
        k[:, j] = 0.0
    for j in held:
        k[j, j] = 1.0
        r_full[j] = value[j]
    solution: Vec = np.linalg.lstsq(k, r_full, _EPS * size)[0]  # type: ignore[assignment]
    return solution


@njit(cache=True)
def _wrong_sign(kkt: Vec, rhs: Vec, x: Vec, fixed: Mask, value: Vec, hi: Vec, frozen: Mask) -> Mask:  # pragma: no cover
    """(n,) the variables fixed at a bound (not ``frozen``) whose multiplier has the wrong sign: the KKT row's
    residual ``g − (h dq + cᵀν)`` at ``x = (dq, ν)`` points into the box."""
    n, size = hi.shape[0], x.shape[0]
    pull = np.empty(n)
    biggest = 0.0
    for i in range(n):
        s = 0.0
        for j in range(size):
            s += kkt[i, j] * x[j]
        pull[i] = rhs[i] - s
        biggest = max(biggest, abs(pull[i]))
    cut = 1e-9 * (1.0 + biggest)
    wrong = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if fixed[i] and not frozen[i]:
            inward = -pull[i] if value[i] >= hi[i] else pull[i]
            wrong[i] = inward > cut
    return wrong


@njit(cache=True)
def _fix_out(dq: Vec, lo: Vec, hi: Vec, fixed: Mask, value: Vec) -> bool:  # pragma: no cover - compiled
    """Fix every variable of ``dq`` outside [lo, hi] (1e-12 tolerance) at the bound it crossed; True if any."""
    any_out = False
    for i in range(dq.shape[0]):
        if dq[i] < lo[i] - 1e-12:
            value[i], fixed[i], any_out = lo[i], True, True
        elif dq[i] > hi[i] + 1e-12:
            value[i], fixed[i], any_out = hi[i], True, True
    return any_out


@njit(cache=True)
def _any_out(dq: Vec, lo: Vec, hi: Vec) -> bool:  # pragma: no cover - compiled
    for i in range(dq.shape[0]):  # noqa: SIM110 - a plain loop compiles
        if dq[i] < lo[i] - 1e-12 or dq[i] > hi[i] + 1e-12:
            return True
    return False


@njit(cache=True)
def _release(kkt: Vec, rhs: Vec, x: Vec, fixed: Mask, value: Vec, lo: Vec, hi: Vec, frozen: Mask, passes: int,
             stats: NDArray[np.int64]) -> tuple[bool, Vec]:  # pragma: no cover - compiled
    """box_solve's release passes (:func:`pipeline.robot.ik.box.release_passes`): (True, step) once a step meets
    both tests, (False, x) when the passes run out or come back to a bound set they had."""
    n, size = lo.shape[0], x.shape[0]
    seen_fixed = np.zeros((passes, size), dtype=np.bool_)
    seen_value = np.zeros((passes, size), dtype=np.int64)
    seen = 0
    for k in range(passes):
        dq = x[:n]
        wrong = _wrong_sign(kkt, rhs, x, fixed, value, hi, frozen)
        if not _any_out(dq, lo, hi) and not wrong.any():
            stats[SETTLED] += 1
            return True, dq
        if k == passes - 1:  # the next solve would go unchecked
            break
        _fix_out(dq, lo, hi, fixed, value)
        for i in range(n):
            if wrong[i]:
                fixed[i] = False
        bits = value.view(np.int64)
        repeat = False
        for s in range(seen):
            same = True
            for i in range(size):
                if seen_fixed[s, i] != fixed[i] or seen_value[s, i] != bits[i]:
                    same = False
                    break
            if same:
                repeat = True
                break
        if repeat:  # each pass depends only on the bound set: one met again repeats, it never settles
            break
        seen_fixed[seen] = fixed
        seen_value[seen] = bits
        seen += 1  # noqa: SIM113 - counts the states kept, not the passes
        x = _fixed_solve(kkt, rhs, fixed, value, stats)
    stats[UNSETTLED] += 1
    return False, x


@njit(cache=True)
def kkt_system(h: Vec, g: Vec, c: Vec, d: Vec, eps: Vec) -> tuple[Vec, Vec]:  # pragma: no cover - compiled
    """The step's KKT system ``[[h, cᵀ], [c, −diag(eps)]] (dq, ν) = (g, d)`` of ``min ½dqᵀh dq − gᵀdq  s.t.  c dq = d``
    softened by ``eps``: (the (n + m)² matrix, the (n + m) right-hand side), new arrays (the off-diagonal softening
    entries −0.0, as numpy's ``−np.diag(eps)``). :func:`box_solve` and
    :func:`pipeline.robot.ik.compiled_active_set.exact_box_solve` both solve it."""
    n, m = g.shape[0], d.shape[0]
    size = n + m
    kkt = np.empty((size, size))
    kkt[:n, :n] = h
    kkt[:n, n:] = c.T
    kkt[n:, :n] = c
    for i in range(m):
        for j in range(m):
            kkt[n + i, n + j] = -eps[i] if i == j else -0.0
    rhs = np.empty(size)
    rhs[:n] = g
    rhs[n:] = d
    return kkt, rhs


@njit(cache=True)
def box_solve(h: Vec, g: Vec, c: Vec, d: Vec, lo: Vec, hi: Vec, eps: Vec, frozen: Mask, passes: int,
              release: bool, stats: NDArray[np.int64]) -> Vec:  # pragma: no cover - compiled
    """min ½dqᵀh dq − gᵀdq  s.t.  c dq = d (softened by ``eps``),  lo ≤ dq ≤ hi,  dq[frozen] = 0: the active set
    of :func:`pipeline.robot.ik.box.box_solve`, step for step."""
    stats[BOXES] += 1
    n, m = g.shape[0], d.shape[0]
    size = n + m
    kkt, rhs = kkt_system(h, g, c, d, eps)
    value = np.zeros(size)
    fixed = np.zeros(size, dtype=np.bool_)
    any_fixed = bool(frozen.any())
    fixed[:n] = frozen
    x = _fixed_solve(kkt, rhs, fixed, value, stats)
    for _ in range(passes - 1):
        if not _fix_out(x[:n], lo, hi, fixed, value):
            break
        any_fixed = True
        x = _fixed_solve(kkt, rhs, fixed, value, stats)
    dq = x[:n]
    if release and m > 0 and any_fixed:
        settled, better = _release(kkt, rhs, x, fixed.copy(), value.copy(), lo, hi, frozen, passes, stats)
        if settled:
            return better.copy()
    if not _any_out(dq, lo, hi):
        return dq.copy()
    return np.minimum(np.maximum(dq, lo), hi)


@njit(cache=True)
def mark_low_points(c_rows: Vec, c_z: Vec, dq: Vec, active: Mask) -> bool:  # pragma: no cover - compiled
    """Mark in ``active`` the floor points not yet held that the step ``dq`` would take below z = 0 (height
    ``c_z + c_rows · dq``, 1e-9 m tolerance); whether any was."""
    low = False
    for p in range(c_z.shape[0]):
        if active[p]:
            continue
        z = 0.0
        for j in range(dq.shape[0]):
            z += c_rows[p, j] * dq[j]
        if c_z[p] + z < -1e-9:
            active[p] = low = True
    return low


@njit(cache=True)
def floor_passes(c_rows: Vec, c_z: Vec, dq: Vec, h: Vec, g: Vec, con: Vec, rhs: Vec, lo: Vec, hi: Vec, eps: Vec,
                 frozen: Mask, release: bool, stats: NDArray[np.int64]) -> Vec:  # pragma: no cover - compiled
    """``dq`` re-solved with the floor points (rows ``c_rows``, heights ``c_z``) it would take below z = 0 held
    there, :data:`FLOOR_PASSES` passes (:func:`pipeline.robot.ik.box.floor_passes`)."""
    points, nv, m = c_z.shape[0], dq.shape[0], rhs.shape[0]
    active = np.zeros(points, dtype=np.bool_)
    for _ in range(FLOOR_PASSES):
        if not mark_low_points(c_rows, c_z, dq, active):
            break
        rows = np.flatnonzero(active)
        k = rows.shape[0]
        con2, rhs2, eps2 = np.empty((m + k, nv)), np.empty(m + k), np.empty(m + k)
        con2[:m], rhs2[:m], eps2[:m] = con, rhs, eps
        for r in range(k):
            con2[m + r] = c_rows[rows[r]]
            rhs2[m + r] = -c_z[rows[r]]
            eps2[m + r] = FLOOR_SOFTENING
        dq = box_solve(h, g, con2, rhs2, lo, hi, eps2, frozen, PASSES, release, stats)
    return dq


@njit(cache=True)
def normal_equations(jac: Vec, err: Vec, sw: Vec, diag_w: Vec, pull_w: Vec, diag_err: Vec,
                     pull_index: NDArray[np.intp]) -> tuple[Vec, Vec]:  # pragma: no cover - compiled
    """``h = (sw ⊙ J)ᵀ(sw ⊙ J) + diag(diag_w)``, ``g = (sw ⊙ J)ᵀ(sw ⊙ r) + Σ_k pull_w[k] ⊙ diag_err[pull_index[k]]``
    (the regularisation tasks' pulls, in their order); each row's products over its nonzero columns only (a frame
    task's row is zero off the joints that move the frame); a row of weight 0 is not read (it adds nothing: a frame
    task of weight 0 may leave its rows unset, :mod:`.frame_rows`)."""
    rows, nv = jac.shape
    h = np.zeros((nv, nv))
    g = np.zeros(nv)
    js = np.empty(nv)
    cols = np.empty(nv, dtype=np.intp)
    for r in range(rows):
        w = sw[r]
        if w == 0.0:
            continue
        nnz = 0
        for j in range(nv):
            a = jac[r, j] * w
            js[j] = a
            if a != 0.0:
                cols[nnz] = j
                nnz += 1
        e = err[r] * w
        for p in range(nnz):
            i = cols[p]
            a = js[i]
            g[i] += a * e
            for t in range(p, nnz):
                j = cols[t]
                h[i, j] += a * js[j]
    for i in range(nv):
        for j in range(i + 1, nv):
            h[j, i] = h[i, j]
        h[i, i] += diag_w[i]
    for k in range(pull_index.shape[0]):
        row = pull_index[k]
        for i in range(nv):
            g[i] += pull_w[k, i] * diag_err[row, i]
    return h, g


@njit(cache=True)
def step(jac: Vec, err: Vec, sw: Vec, hard_rows: NDArray[np.intp], eps_hard: Vec, diag_w: Vec, pull_w: Vec,
         diag_err: Vec, pull_index: NDArray[np.intp], extra_con: Vec, extra_rhs: Vec, extra_eps: Vec, lo_q: Vec,
         hi_q: Vec, q: Vec, frozen: Mask, release: bool, c_rows: Vec, c_z: Vec,
         stats: NDArray[np.int64]) -> Vec:  # pragma: no cover - compiled
    """One Gauss–Newton step ``dq`` (nv) of :class:`pipeline.robot.ik.solver.IKProblem`: the normal equations, the
    hard rows (``hard_rows`` of the stack, then ``extra_*``: the hard diagonal tasks) as equalities, the joint box
    ``lo_q − q_j ≤ dq_j ≤ hi_q − q_j`` (the base free), then the floor points (rows ``c_rows``, heights ``c_z``;
    none: zero rows)."""
    nv = jac.shape[1]
    h, g = normal_equations(jac, err, sw, diag_w, pull_w, diag_err, pull_index)
    k, e = hard_rows.shape[0], extra_rhs.shape[0]
    con, rhs, eps = np.empty((k + e, nv)), np.empty(k + e), np.empty(k + e)
    for r in range(k):
        con[r] = jac[hard_rows[r]]
        rhs[r] = err[hard_rows[r]]
        eps[r] = eps_hard[r]
    con[k:], rhs[k:], eps[k:] = extra_con, extra_rhs, extra_eps
    lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
    for j in range(6, nv):
        lo[j] = lo_q[j - 6] - q[j + 1]
        hi[j] = hi_q[j - 6] - q[j + 1]
    dq = box_solve(h, g, con, rhs, lo, hi, eps, frozen, PASSES, release, stats)
    if c_z.shape[0]:
        dq = floor_passes(c_rows, c_z, dq, h, g, con, rhs, lo, hi, eps, frozen, release, stats)
    return dq
