"""The punch controller's weighted-mode joint rates in one compiled call (numba; issue #24).

:func:`weighted_rates` is the arithmetic of :meth:`~plugins.punch.controller.PunchController.joint_rates` without a
feature space, from the Jacobians of one kinematic pass, as plain loops over the small matrices (no NumPy call per
product, no LAPACK call per solve):

1. the base eliminated with the support sole fixed: ``B = −J_s,b⁻¹ J_s,j`` (Gaussian elimination with partial
   pivoting), ``[C; J_C,s] = J_j + J_b B``;
2. ``C⁺ = W⁻¹ Cᵀ (C W⁻¹ Cᵀ)⁻¹`` and ``J_ds = J_C,s − (J_C,s C⁺) C``, ``J_ds⁺`` damped, ``q̇₁ = J_ds⁺ ċ``;
3. the punch in the null space: ``J̃ = J_ra − (J_ra [C⁺ | J_ds⁺]) [C; J_ds]``, ``k = J̃⁺ (ṙ − J_ra q̇₁)`` (arm weights,
   damped), ``q̇ = q̇₁ + k − [C⁺ | J_ds⁺] ([C; J_ds] k)``.

Every damped right inverse ``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹`` is a Cholesky solve of its m × m normal equations with
the conditioning test of :func:`~pipeline.control.pseudo_inverse.gram_pinv` (``tr(G) tr(G⁻¹)`` at most
:data:`~pipeline.control.pseudo_inverse.GRAM_MAX_COND`). Where a test fails (a singular base Jacobian, normal
equations not positive definite or ill-conditioned) it returns False and writes nothing useful: the caller then
takes the NumPy/LAPACK path, whose SVD fallback handles those postures. The same maths in another order of
operations: the rates agree with the NumPy path to rounding (~1e-15 relative), not bit for bit.
"""

# numba-cache-depends: pipeline/control/pseudo_inverse.py sha256=d79da040e744b058

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pipeline.control.pseudo_inverse import GRAM_MAX_COND

Vec = NDArray[np.float64]

MAX_COND = GRAM_MAX_COND


@njit(cache=True)
def _solve(a: Vec, b: Vec) -> bool:
    """Overwrite ``b`` (m, k) with ``a⁻¹ b`` for the square ``a`` (m, m), which is destroyed; False if singular."""
    m = a.shape[0]
    k = b.shape[1]
    for c in range(m):
        p = c
        big = abs(a[c, c])
        for r in range(c + 1, m):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                p = r
        if big == 0.0:
            return False
        if p != c:
            for j in range(m):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            for j in range(k):
                b[c, j], b[p, j] = b[p, j], b[c, j]
        for r in range(c + 1, m):
            f = a[r, c] / a[c, c]
            if f != 0.0:
                for j in range(c + 1, m):
                    a[r, j] -= f * a[c, j]
                for j in range(k):
                    b[r, j] -= f * b[c, j]
    for c in range(m - 1, -1, -1):
        for j in range(k):
            s = b[c, j]
            for i in range(c + 1, m):
                s -= a[c, i] * b[i, j]
            b[c, j] = s / a[c, c]
    return True


@njit(cache=True)
def _right_inverse(j: Vec, inv_w: Vec, ridge: float, out: Vec, col: int) -> bool:
    """Write ``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + ridge I)⁻¹`` (n, m) of ``j`` (m, n) into ``out[:, col:col + m]``; False where
    the normal equations are not positive definite or ``tr(G) tr(G⁻¹)`` exceeds :data:`MAX_COND`."""
    m, n = j.shape
    g = np.zeros((m, m))
    for r in range(m):
        for c in range(r + 1):
            s = 0.0
            for i in range(n):
                s += j[r, i] * inv_w[i] * j[c, i]
            g[r, c] = s
            g[c, r] = s
        g[r, r] += ridge
    trace = 0.0
    for r in range(m):
        trace += g[r, r]
    low = np.zeros((m, m))  # G = L Lᵀ
    for r in range(m):
        for c in range(r + 1):
            s = g[r, c]
            for i in range(c):
                s -= low[r, i] * low[c, i]
            if r == c:
                if not s > 0.0:
                    return False
                low[r, r] = np.sqrt(s)
            else:
                low[r, c] = s / low[c, c]
    inv = np.zeros((m, m))  # L⁻¹ (lower), tr(G⁻¹) = ‖L⁻¹‖²
    for c in range(m):
        inv[c, c] = 1.0 / low[c, c]
        for r in range(c + 1, m):
            s = 0.0
            for i in range(c, r):
                s -= low[r, i] * inv[i, c]
            inv[r, c] = s / low[r, r]
    inv_trace = 0.0
    for r in range(m):
        for c in range(r + 1):
            inv_trace += inv[r, c] * inv[r, c]
    bound = trace * inv_trace
    if not (0.0 < bound <= MAX_COND):
        return False
    g_inv = np.zeros((m, m))  # G⁻¹ = L⁻ᵀ L⁻¹
    for r in range(m):
        for c in range(r + 1):
            s = 0.0
            for i in range(r, m):
                s += inv[i, r] * inv[i, c]
            g_inv[r, c] = s
            g_inv[c, r] = s
    for i in range(n):
        for c in range(m):
            s = 0.0
            for r in range(m):
                s += j[r, i] * g_inv[r, c]
            out[i, col + c] = inv_w[i] * s
    return True


@njit(cache=True)
def weighted_rates(support: Vec, stack: Vec, hand: Vec, com_vel: Vec, hand_vel: Vec, com_inv_w: Vec,
                   arm_inv_w: Vec, damping: float, v: Vec) -> bool:
    """Write the velocity ``[v_b, q̇]`` (nv,) into ``v`` from the support sole's Jacobian ``support`` (6, nv), the other
    sole's over the CoM's ``stack`` (9, nv), the hand's ``hand`` (3, n), the CoM velocity ``com_vel`` (3,), the hand
    velocity ``hand_vel`` (3,) and the reciprocal weights of the CoM and of the arm task (n,) (module docstring);
    False (``v`` undefined) where the NumPy path must be taken."""
    nv = support.shape[1]
    n = nv - 6
    ridge = damping * damping if damping > 0 else 0.0
    a = np.empty((6, 6))
    base = np.empty((6, n))
    for r in range(6):
        for c in range(6):
            a[r, c] = support[r, c]
        for c in range(n):
            base[r, c] = -support[r, 6 + c]
    if not _solve(a, base):
        return False
    cj = np.empty((9, n))  # [C; J_ds]
    for r in range(9):
        for c in range(n):
            s = stack[r, 6 + c]
            for i in range(6):
                s += stack[r, i] * base[i, c]
            cj[r, c] = s
    pj = np.empty((n, 9))  # [C⁺ | J_ds⁺]
    if not _right_inverse(cj[:6], com_inv_w, 0.0, pj, 0):
        return False
    t = np.zeros((3, 6))  # J_C,s C⁺
    for r in range(3):
        for c in range(6):
            s = 0.0
            for i in range(n):
                s += cj[6 + r, i] * pj[i, c]
            t[r, c] = s
    for r in range(3):
        for c in range(n):
            s = cj[6 + r, c]
            for i in range(6):
                s -= t[r, i] * cj[i, c]
            cj[6 + r, c] = s
    if not _right_inverse(cj[6:], com_inv_w, ridge, pj, 6):
        return False
    qd1 = np.zeros(n)
    for i in range(n):
        s = 0.0
        for c in range(3):
            s += pj[i, 6 + c] * com_vel[c]
        qd1[i] = s
    hp = np.zeros((3, 9))  # J_ra [C⁺ | J_ds⁺]
    for r in range(3):
        for c in range(9):
            s = 0.0
            for i in range(n):
                s += hand[r, i] * pj[i, c]
            hp[r, c] = s
    proj = np.empty((3, n))
    err = np.empty(3)
    for r in range(3):
        s = hand_vel[r]
        for c in range(n):
            p = hand[r, c]
            for i in range(9):
                p -= hp[r, i] * cj[i, c]
            proj[r, c] = p
            s -= hand[r, c] * qd1[c]
        err[r] = s
    arm = np.empty((n, 3))
    if not _right_inverse(proj, arm_inv_w, ridge, arm, 0):
        return False
    k = np.empty(n)
    for i in range(n):
        k[i] = arm[i, 0] * err[0] + arm[i, 1] * err[1] + arm[i, 2] * err[2]
    ck = np.zeros(9)
    for r in range(9):
        s = 0.0
        for i in range(n):
            s += cj[r, i] * k[i]
        ck[r] = s
    for i in range(n):
        s = 0.0
        for r in range(9):
            s += pj[i, r] * ck[r]
        v[6 + i] = qd1[i] + k[i] - s
    for r in range(6):
        s = 0.0
        for i in range(n):
            s += base[r, i] * v[6 + i]
        v[r] = s
    return True
