"""Issue #24: the controller's Cholesky solve of the damped normal equations is the SVD pseudo-inverse.

:func:`~plugins.punch.controller.damped_right_inverse` solves ``(J W⁻¹ Jᵀ + λ² I) X = J W⁻¹`` by LAPACK's Cholesky
(``dposv``) instead of taking the SVD; on well-conditioned Jacobians it must equal
:func:`~pipeline.control.pseudo_inverse.weighted_pinv` to rounding, and where the normal equations are ill-conditioned
or singular it must hand over to the SVD path, so it still equals the (truncated) SVD pseudo-inverse.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.pseudo_inverse import gram_pinv, weighted_pinv
from plugins.punch.controller import damped_right_inverse


def _jacobian(rng: np.random.Generator, rows: int, cond: float) -> np.ndarray:
    """A random (rows, 21) Jacobian with singular values spread log-evenly from 1 down to 1 / cond."""
    u = np.linalg.qr(rng.standard_normal((rows, rows)))[0]
    v = np.linalg.qr(rng.standard_normal((21, rows)))[0]
    return (u * np.geomspace(1.0, 1.0 / cond, rows)) @ v.T


@pytest.mark.parametrize("rows", [3, 6])
@pytest.mark.parametrize("damping", [0.0, 1e-4, 0.1])
@pytest.mark.parametrize("weighted", [False, True])
def test_well_conditioned_jacobians_give_the_svd_pseudo_inverse(rows, damping, weighted):
    rng = np.random.default_rng(rows + 10 * int(weighted))
    for _ in range(20):
        j = _jacobian(rng, rows, cond=rng.uniform(1.0, 100.0))
        w = rng.uniform(0.5, 100.0, 21) if weighted else None
        want = weighted_pinv(j, w, damping)
        got = damped_right_inverse(j, None if w is None else 1.0 / w, damping)
        assert got.shape == (21, rows)
        assert np.allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())


@pytest.mark.parametrize("rows", [3, 6])
def test_ill_conditioned_jacobians_give_the_svd_pseudo_inverse(rows):
    """Condition 1e3 (normal equations 1e6: still solved by Cholesky, to ~1e-10 relative), 1e6 (1e12: beyond the
    bound, the SVD path, exactly gram_pinv's; against ``weighted_pinv(j, w)`` the weights 1 / (1 / w) differ by
    rounding, which the condition number turns into ~1e-10) and exactly rank-deficient (a repeated row: singular
    normal equations)."""
    rng = np.random.default_rng(100 + rows)
    w = rng.uniform(0.5, 2.0, 21)
    for cond, tol in ((1e3, 1e-8), (1e6, 1e-8)):
        for damping in (0.0, 1e-4):
            j = _jacobian(rng, rows, cond)
            want = weighted_pinv(j, w, damping)
            got = damped_right_inverse(j, 1.0 / w, damping)
            assert np.allclose(got, want, rtol=0, atol=tol * np.abs(want).max()), (cond, damping)
            if cond > 1e4 and damping == 0.0:
                assert np.array_equal(got, gram_pinv(j, 1.0 / w, damping))  # the SVD path was taken
    deficient = rng.standard_normal((rows, 21))
    deficient[-1] = deficient[0]
    want = weighted_pinv(deficient, w)
    assert np.abs(want).max() < 1e3  # the truncated pseudo-inverse is bounded; an LU/Cholesky inverse would not be
    assert np.allclose(damped_right_inverse(deficient, 1.0 / w, 0.0), want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_the_result_is_a_right_inverse_of_the_jacobian():
    rng = np.random.default_rng(5)
    j = _jacobian(rng, 6, cond=30.0)
    inv_w = 1.0 / rng.uniform(0.5, 100.0, 21)
    x = damped_right_inverse(j, inv_w, 0.0)
    assert np.allclose(j @ x, np.eye(6), atol=1e-12)
    # and the W-weighted minimum-norm one: its columns lie in W⁻¹ range(Jᵀ)
    assert np.allclose(x, inv_w[:, None] * (j.T @ np.linalg.lstsq((j * inv_w) @ j.T, np.eye(6), rcond=None)[0]),
                       atol=1e-10)
