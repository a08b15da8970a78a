"""ZMP preview control of the cart-table model (Kajita et al., ICRA 2003, "Biped walking pattern generation
by using preview control of zero-moment point"; the servo form with integral action of Katayama et al. 1985).

Per horizontal axis, the cart-table model with the CoM at the constant height ``z_c`` and the CoM jerk ``u``
as input, sampled every ``dt``::

    x_{k+1} = A x_k + B u_k,   x = [c, ċ, c̈],   A = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]],
                                                 B = [dt³/6, dt²/2, dt]
    p_k = C x_k,               C = [1, 0, −z_c / g]                       (the cart-table ZMP)

The controller minimises Σ Q_e e_k² + R Δu_k² ... in Kajita's form Σ Q_e (p_k − p^ref_k)² + R u_k² over the
augmented state [Σe; x] (the error sum gives integral action); with ``P`` the solution of the discrete
algebraic Riccati equation of the augmented system (scipy.linalg.solve_discrete_are)::

    u_k = −G_i Σ_{i≤k} (p_i − p^ref_i) − G_x x_k − Σ_{l=1}^{N} G_d(l) p^ref_{k+l}

with the gains of Kajita's eq. (7)–(9) (``G_d`` computed by the recursion of the closed loop). Beyond the end
of the reference its last value is held, and the CoM starts at rest over the first reference point.
Interpretations: ``Q_e = 1``, ``R = 1e-6`` and a 1.6 s preview are Kajita's values (he used dt = 5 ms);
the same weights serve other sample times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_discrete_are

from pipeline.control._arrays import as_array
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class PreviewResult:
    com: Vec
    """(N, d) [m] CoM."""
    com_vel: Vec
    """(N, d) [m/s] CoM velocity."""
    com_acc: Vec
    """(N, d) [m/s²] CoM acceleration."""
    zmp: Vec
    """(N, d) [m] cart-table ZMP ``c − z_c c̈ / g`` of the planned CoM (the model's output)."""


class PreviewController:
    """Kajita's preview controller for one sample time and CoM height; see the module docstring."""

    def __init__(self, dt: float, com_height: float, preview: float = 1.6, q_e: float = 1.0,
                 r: float = 1e-6) -> None:
        if not (dt > 0 and com_height > 0 and preview >= dt and q_e > 0 and r > 0):
            raise InputError(f"PreviewController: dt, com_height, q_e and r must be > 0 and preview >= dt; got "
                             f"dt={dt}, com_height={com_height}, preview={preview}, q_e={q_e}, r={r}")
        self.dt, self.com_height = float(dt), float(com_height)
        self.steps = round(preview / dt)
        a = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        b = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
        c = np.array([[1.0, 0.0, -com_height / GRAVITY]])
        a_t = np.block([[np.ones((1, 1)), c @ a], [np.zeros((3, 1)), a]])
        b_t = np.vstack([c @ b, b])
        i_t = np.array([[1.0], [0.0], [0.0], [0.0]])
        q_t = np.zeros((4, 4))
        q_t[0, 0] = q_e
        p = solve_discrete_are(a_t, b_t, q_t, np.array([[r]]))
        inv = 1.0 / (r + (b_t.T @ p @ b_t).item())
        self.gain_i = inv * (b_t.T @ p @ i_t).item()
        self.gain_x = (inv * (b_t.T @ p @ a_t[:, 1:])).ravel()
        closed = a_t - b_t @ (inv * (b_t.T @ p @ a_t))
        x = -closed.T @ p @ i_t
        gains = np.empty(self.steps)
        gains[0] = -self.gain_i
        for k in range(1, self.steps):
            gains[k] = inv * (b_t.T @ x).item()
            x = closed.T @ x
        self.gain_d = gains
        self._a, self._b, self._c = a, b.ravel(), c.ravel()

    def track(self, zmp_ref: ArrayLike) -> PreviewResult:
        """The CoM (N, d) whose cart-table ZMP follows ``zmp_ref`` (N, d) [m], starting at rest over it."""
        ref = as_array("zmp_ref", zmp_ref)
        if ref.ndim == 1:
            ref = ref[:, None]
        if ref.ndim != 2 or len(ref) < 2:
            raise InputError(f"PreviewController.track: expected zmp_ref of shape (N >= 2, d), got {np.shape(zmp_ref)}",
                             shape=np.shape(zmp_ref))
        origin = ref[0].copy()  # the truncated preview sum is not exactly translation invariant: plan about ref[0]
        ref = ref - origin
        n = len(ref)
        padded = np.concatenate([ref, np.repeat(ref[-1:], self.steps, axis=0)])
        state = np.zeros((3, ref.shape[1]))
        state[0] = ref[0]
        err_sum = np.zeros(ref.shape[1])
        out = np.empty((n, 3, ref.shape[1]))
        for k in range(n):
            out[k] = state
            err_sum += self._c @ state - ref[k]
            u = -self.gain_i * err_sum - self.gain_x @ state - self.gain_d @ padded[k + 1:k + 1 + self.steps]
            state = self._a @ state + np.outer(self._b, u)
        zmp = np.einsum("j,kjd->kd", self._c, out) + origin
        return PreviewResult(com=out[:, 0] + origin, com_vel=out[:, 1], com_acc=out[:, 2], zmp=zmp)
