"""ZMP-feasible CoM re-planning with the cart-table model (dissertation eq. 4.7–4.8, App. B eq. B.9).

A demonstration retargeted to a smaller robot keeps the human's CoM path, which need not be balanced for
the robot: its cart-table ZMP ``p = c − h c̈ / g`` can leave the support polygon. Re-planning keeps the
demonstration's ZMP wherever it is feasible and moves it to the nearest point of the support polygon
(shrunk by a margin) where it is not (:func:`project_into_polygon`); :func:`com_for_zmp` then finds the CoM
path whose cart-table ZMP is exactly that reference.

Per horizontal axis, with the CoM height ``h`` above the ground held constant (ω² = g / h), the discrete
cart-table model on samples ``k = 0 … N−1`` spaced ``dt`` is::

    p_k = c_k − (c_{k+1} − 2 c_k + c_{k−1}) / (ω² dt²)

a tridiagonal system in ``c`` for a given ``p`` (the two-point boundary-value problem of the inverted
pendulum: the bounded solution is ``c = (ω/2) ∫ e^{−ω|t−s|} p(s) ds`` away from the ends). The ends are
held at given ``c_0`` and ``c_{N−1}``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_banded

from pipeline.control._arrays import as_array
from pipeline.errors import InputError

Vec = NDArray[np.float64]


def project_into_polygon(point: ArrayLike, hull: ArrayLike) -> Vec:
    """The point (2,) of the CCW convex polygon ``hull`` (H, 2) nearest to ``point`` (itself when inside).

    A hull of one point or a segment projects onto that point or segment.
    """
    p = as_array("point", point, shape=(2,))
    h = as_array("hull", hull, ndim=2)
    if h.shape[0] == 0 or h.shape[1] != 2:
        raise InputError(f"project_into_polygon: expected a hull of shape (H >= 1, 2), got {h.shape}",
                         shape=h.shape)
    if len(h) == 1:
        return h[0].copy()
    edges = np.roll(h, -1, axis=0) - h
    rel = p - h
    if len(h) >= 3 and np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0):
        return p.copy()
    t = np.clip(np.einsum("ij,ij->i", rel, edges) / np.maximum(np.einsum("ij,ij->i", edges, edges), 1e-300),
                0.0, 1.0)
    nearest = h + t[:, None] * edges
    return np.asarray(nearest[int(np.argmin(np.linalg.norm(p - nearest, axis=1)))])


def com_for_zmp(zmp: ArrayLike, dt: float, omega: float, start: ArrayLike, end: ArrayLike) -> Vec:
    """CoM samples (N, d) whose discrete cart-table ZMP is ``zmp`` (N, d) at samples 1 … N−2.

    ``omega`` [1/s] = sqrt(g / h); ``start`` and ``end`` (d,) fix the first and last CoM [m].
    """
    p = as_array("zmp", zmp)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[0] < 3:
        raise InputError(f"com_for_zmp: expected zmp of shape (N >= 3, d), got {np.shape(zmp)}",
                         shape=np.shape(zmp))
    if not (dt > 0 and omega > 0):
        raise InputError(f"com_for_zmp: dt and omega must be > 0, got dt={dt}, omega={omega}", dt=dt, omega=omega)
    c0 = as_array("start", start).reshape(-1)
    c1 = as_array("end", end).reshape(-1)
    if c0.shape != (p.shape[1],) or c1.shape != (p.shape[1],):
        raise InputError(f"com_for_zmp: start and end need {p.shape[1]} values, got {c0.shape} and {c1.shape}")
    n = p.shape[0]
    a = (omega * dt) ** 2
    # row k (1 … N−2): c_{k−1} − (2 + a) c_k + c_{k+1} = −a p_k; rows 0 and N−1 fix the ends
    bands = np.zeros((3, n))
    bands[0, 2:] = 1.0
    bands[1, :] = -(2.0 + a)
    bands[2, :-2] = 1.0
    bands[1, 0] = bands[1, -1] = 1.0
    rhs = -a * p.copy()
    rhs[0], rhs[-1] = c0, c1
    return np.asarray(solve_banded((1, 1), bands, rhs))


def cart_table_zmp_discrete(com: ArrayLike, dt: float, omega: float) -> Vec:
    """The discrete cart-table ZMP (N−2, d) ``c_k − Δ²c_k / (ω² dt²)`` at samples 1 … N−2 of ``com`` (N, d)."""
    c = as_array("com", com)
    if c.ndim == 1:
        c = c[:, None]
    return np.asarray(c[1:-1] - (c[2:] - 2 * c[1:-1] + c[:-2]) / (omega * dt) ** 2)
