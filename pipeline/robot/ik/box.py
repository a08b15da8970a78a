"""The step's box / equality active set in numpy: the reference of :mod:`pipeline.robot.ik.compiled_step`, which
:class:`pipeline.robot.ik.solver.IKProblem` runs by default (``IKConfig(compiled=False)`` runs this one; it is the
solver's code as of before issue #24, bit for bit). :func:`box_solve` is the public box solve."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgesv as _gesv

Vec = NDArray[np.float64]


def floor_passes(c_rows: Vec, c_z: Vec, dq: Vec, h: Vec, g: Vec, con: Vec, rhs: Vec, lo: Vec, hi: Vec, eps: Vec,
                 fixed: NDArray[np.bool_], release: bool = False) -> Vec:
    """``dq`` re-solved with the floor points (rows ``c_rows``, heights ``c_z``) it would take below z = 0 held
    there (active set, 3 passes)."""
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
        better = release_passes(kkt, rhs, x, fixed.copy(), value.copy(), lo, hi, frozen, passes)
        if better is not None:
            return better
    below, above = dq < lo_t, dq > hi_t
    if not (below.any() or above.any()):
        return dq
    return np.asarray(np.clip(dq, lo, hi))


def release_passes(kkt: Vec, rhs: Vec, x: Vec, fixed: NDArray[np.bool_], value: Vec, lo: Vec, hi: Vec,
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
