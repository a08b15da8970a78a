"""Pseudo-inverses for redundancy resolution (eq. 4.13–4.15, 4.24, 5.5).

* :func:`damped_pinv`: Moore–Penrose ``J⁺ = Jᵀ(J Jᵀ)⁻¹`` (eq. 5.5), optionally damped
  ``Jᵀ(J Jᵀ + λ² I)⁻¹`` (damped least squares), computed from the SVD so it also holds for rank-deficient J.
* :func:`weighted_pinv`: ``J_W⁺ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹`` (eq. 4.14), the solution of
  ``min q̇ᵀ W q̇  s.t.  J q̇ = ṙ``; W is a vector of diagonal weights (the dissertation's ``diag{w_i}``) or an SPD
  matrix. Computed as ``L⁻ᵀ (J L⁻ᵀ)⁺`` with ``W = L Lᵀ``, equal to eq. 4.14 at full row rank.
* :func:`null_space_projector`: ``I − J⁺ J`` for the (weighted) pseudo-inverse.
* :func:`gram_pinv`: the same (weighted, damped) pseudo-inverse for control loops, in closed form from the m × m
  normal equations ``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹`` with no input checks; equal to :func:`weighted_pinv` up to
  rounding, and it *is* :func:`weighted_pinv` when those equations are ill-conditioned.
* :func:`redundancy_resolution`: ``q̇ = J⁺ ṙ + (I − J⁺ J) k`` (eq. 4.13, 4.15, 5.5).
* :func:`task_priority`: a second task in the null space of the first (eq. 4.24):
  ``k = J̃₂⁺ (ṙ₂ − J₂ J₁⁺ ṙ₁)``, ``J̃₂ = J₂ (I − J₁⁺ J₁)``, then eq. 4.15 with this k (Yoshikawa 1990).
  (The dissertation prints ``J̃⁺ = J₂(I − J⁺J)``; the tilde is the projected Jacobian, ``J̃⁺`` its inverse.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array, diagonal_weights, weight_matrix
from pipeline.errors import InputError

Vec = NDArray[np.float64]

RCOND = 1e-10
"""Singular values below ``RCOND · σ_max`` count as zero in the undamped pseudo-inverses."""


def _matrix(name: str, value: ArrayLike) -> Vec:
    return as_array(name, value, ndim=2)


def damped_pinv(jacobian: ArrayLike, damping: float = 0.0, rcond: float = RCOND) -> Vec:
    """Pseudo-inverse (n, m) of J (m, n); ``damping`` λ ≥ 0 gives ``Jᵀ (J Jᵀ + λ² I)⁻¹``."""
    j = _matrix("jacobian", jacobian)
    if damping < 0:
        raise InputError(f"damped_pinv: damping must be >= 0, got {damping}", damping=damping)
    u, s, vt = np.linalg.svd(j, full_matrices=False)
    if damping > 0:
        inv = s / (s**2 + damping**2)
    else:
        inv = np.zeros_like(s)
        keep = s > rcond * (s.max() if s.size else 0.0)
        inv[keep] = 1.0 / s[keep]
    return np.asarray((vt.T * inv) @ u.T)


def weighted_pinv(jacobian: ArrayLike, weights: ArrayLike | None = None, damping: float = 0.0,
                  rcond: float = RCOND) -> Vec:
    """Weighted pseudo-inverse (n, m) ``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹`` of J (m, n) (eq. 4.14).

    ``weights``: None (W = I), n positive diagonal weights, or an (n, n) SPD matrix. W is the cost of
    ``q̇ᵀ W q̇``: a large weight makes a joint move less, a small one makes it move more. (Read this way, the
    dissertation's 3.0 on the body joints of the arm controller keeps the body still as it says, but its
    0.01 on the right arm of the CoM controller would make the arm do most of the CoM motion, the opposite of
    its stated aim; pass the reciprocal weights to get the other reading.)
    """
    j = _matrix("jacobian", jacobian)
    if weights is not None and np.ndim(weights) == 1:
        # diagonal W: L = diag(√w), so J_W⁺ = diag(1/√w) (J diag(1/√w))⁺ without the matrix solves
        inv_sqrt = 1.0 / np.sqrt(diagonal_weights(weights, j.shape[1]))
        return np.asarray(inv_sqrt[:, None] * damped_pinv(j * inv_sqrt, damping, rcond))
    w = weight_matrix(weights, j.shape[1])
    if w is None:
        return damped_pinv(j, damping, rcond)
    chol = np.linalg.cholesky(w)  # W = L Lᵀ
    # A = J L⁻ᵀ; J_W⁺ = L⁻ᵀ A⁺
    a = np.linalg.solve(chol, j.T).T
    return np.asarray(np.linalg.solve(chol.T, damped_pinv(a, damping, rcond)))


GRAM_MAX_COND = 1e8
"""Above this bound on the condition number of ``J W⁻¹ Jᵀ + λ² I``, :func:`gram_pinv` takes the SVD path: below it the
normal equations lose at most ``1e8 · ε ≈ 2e-8`` relative, and ill-conditioned undamped Jacobians (whose small
singular values the SVD path truncates at ``RCOND``) are handled exactly as :func:`weighted_pinv` does."""


def gram_pinv(jacobian: Vec, inv_weights: Vec | None = None, damping: float = 0.0) -> Vec:
    """``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹`` (n, m) of a float array J (m, n) by one small m × m inverse (hot loops).

    ``inv_weights``: the reciprocals (n,) of positive diagonal weights W, or None (W = I). Mathematically the
    pseudo-inverse of :func:`weighted_pinv` (``weights = 1 / inv_weights``) wherever the normal equations are
    regular (damping > 0, or J of full row rank); it falls back to :func:`weighted_pinv` (SVD) when their
    condition number exceeds :data:`GRAM_MAX_COND` or they are singular. The arguments are *not* checked: pass
    finite arrays of the right shapes (validate once, outside the loop).
    """
    jw = jacobian if inv_weights is None else jacobian * inv_weights  # J W⁻¹
    gram = jw @ jacobian.T
    if damping > 0:
        gram.flat[:: gram.shape[0] + 1] += damping * damping
    try:
        inv = np.linalg.inv(gram)
    except np.linalg.LinAlgError:
        inv = None
    # SPD: cond₂ ≤ tr(G) tr(G⁻¹) ≤ m² cond₂, a cheap bound that also catches a garbage (non-positive) inverse
    if inv is None or not 0.0 < float(gram.trace()) * float(inv.trace()) <= GRAM_MAX_COND:
        return weighted_pinv(jacobian, None if inv_weights is None else 1.0 / inv_weights, damping)
    return np.asarray(jw.T @ inv)


def null_space_projector(jacobian: ArrayLike, weights: ArrayLike | None = None, damping: float = 0.0,
                         pinv: ArrayLike | None = None) -> Vec:
    """``I − J⁺ J`` (n, n) with the (weighted) pseudo-inverse; ``pinv`` reuses one already computed."""
    j = _matrix("jacobian", jacobian)
    jp = weighted_pinv(j, weights, damping) if pinv is None else as_array("pinv", pinv, shape=(j.shape[1],
                                                                                               j.shape[0]))
    return np.eye(j.shape[1]) - jp @ j


def redundancy_resolution(jacobian: ArrayLike, task_velocity: ArrayLike, weights: ArrayLike | None = None,
                          k: ArrayLike | None = None, damping: float = 0.0) -> Vec:
    """Joint rates (n,) ``q̇ = J⁺ ṙ + (I − J⁺ J) k`` (eq. 4.13/4.15) for J (m, n), ṙ (m,), k (n,)."""
    j = _matrix("jacobian", jacobian)
    r = as_array("task_velocity", task_velocity, shape=(j.shape[0],))
    jp = weighted_pinv(j, weights, damping)
    qdot = jp @ r
    if k is not None:
        kk = as_array("k", k, shape=(j.shape[1],))
        qdot = qdot + kk - jp @ (j @ kk)
    return np.asarray(qdot)


def task_priority(jacobian: ArrayLike, task_velocity: ArrayLike, secondary_jacobian: ArrayLike,
                  secondary_velocity: ArrayLike, weights: ArrayLike | None = None,
                  secondary_weights: ArrayLike | None = None, damping: float = 0.0,
                  secondary_damping: float = 0.0) -> Vec:
    """Joint rates (n,) for a primary task and a secondary task in its null space (eq. 4.15 with eq. 4.24).

    ``q̇ = J⁺ ṙ + (I − J⁺ J) k``, ``k = J̃₂⁺ (ṙ₂ − J₂ J⁺ ṙ)``, ``J̃₂ = J₂ (I − J⁺ J)``; J⁺ is weighted with
    ``weights``, J̃₂⁺ with ``secondary_weights`` (the dissertation uses different weights for the two). The
    primary task is met exactly (to first order) whatever the secondary asks.
    """
    j1 = _matrix("jacobian", jacobian)
    j2 = _matrix("secondary_jacobian", secondary_jacobian)
    if j2.shape[1] != j1.shape[1]:
        raise InputError(f"task_priority: both Jacobians need the same number of columns; got {j1.shape} and "
                         f"{j2.shape}", shape=(j1.shape, j2.shape))
    r1 = as_array("task_velocity", task_velocity, shape=(j1.shape[0],))
    r2 = as_array("secondary_velocity", secondary_velocity, shape=(j2.shape[0],))
    j1p = weighted_pinv(j1, weights, damping)
    projector = np.eye(j1.shape[1]) - j1p @ j1
    primary = j1p @ r1
    k = weighted_pinv(j2 @ projector, secondary_weights, secondary_damping) @ (r2 - j2 @ primary)
    return np.asarray(primary + projector @ k)
