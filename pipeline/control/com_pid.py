"""CoM control by manipulating the ZMP: the linear inverted pendulum and its PID controller (eq. 4.7–4.11).

The mass-concentrated model linearised about an equilibrium moves horizontally as (eq. 4.7–4.8)::

    r̈^CoM = ω² (r^CoM − r^ZMP),      ω = sqrt((r̈_z^CoM + g) / (r_z^CoM − r_z^ZMP))

and, with ω constant, ``d³r^CoM/dt³ = ω² (ṙ^CoM − ṙ^ZMP)`` (eq. 4.9). After Sugihara & Nakamura (2002) the ZMP
velocity is a PID of the CoM velocity error, the CoM velocity reference a P of the position error
(eq. 4.10–4.11)::

    ṙ^ZMP = (K_P + K_I / s + K_D s)(ṙ_ref^CoM − ṙ^CoM),      ṙ_ref^CoM = K_C (r_ref^CoM − r^CoM)

Closed loop (per axis) the characteristic polynomial is
``s⁴ − ω² K_D s³ − ω² (1 + K_P + K_D K_C) s² − ω² (K_P K_C + K_I) s − ω² K_I K_C``
(:func:`closed_loop_polynomial`) and the DC gain from ``r_ref`` to ``r^CoM`` is 1 (final-value theorem). To
accelerate the CoM forward the ZMP must first move back, so with these signs the stabilising gains have
K_D < 0, K_I < 0 (for K_C > 0) and 1 + K_P + K_D K_C < 0; :func:`pid_gains_for_poles` places the poles.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError

Vec = NDArray[np.float64]


def lip_omega(com_height: float, com_z_acceleration: float = 0.0, gravity: float = GRAVITY) -> float:
    """ω [1/s] of eq. 4.7–4.8 from the CoM height above the ZMP [m] and the vertical CoM acceleration."""
    if not (com_height > 0 and com_z_acceleration + gravity > 0):
        raise InputError(f"lip_omega: the CoM must be above the ZMP and z̈ + g > 0; got height {com_height} m, "
                         f"z̈ + g = {com_z_acceleration + gravity}", com_height=com_height)
    return float(np.sqrt((com_z_acceleration + gravity) / com_height))


class LinearInvertedPendulum:
    """The horizontal CoM dynamics r̈ = ω² (r − p) of eq. 4.7–4.8, any number of axes."""

    def __init__(self, omega: float) -> None:
        if not omega > 0:
            raise InputError(f"LinearInvertedPendulum: omega must be > 0 1/s, got {omega}", omega=omega)
        self.omega = float(omega)

    def acceleration(self, com: ArrayLike, zmp: ArrayLike) -> Vec:
        return self.omega**2 * (as_array("com", com) - as_array("zmp", zmp))

    def step(self, com: ArrayLike, com_velocity: ArrayLike, zmp: ArrayLike, dt: float) -> tuple[Vec, Vec]:
        """CoM position and velocity after ``dt`` [s] with the ZMP held at ``zmp`` (exact solution)."""
        x = as_array("com", com) - as_array("zmp", zmp)
        v = as_array("com_velocity", com_velocity)
        ch, sh = np.cosh(self.omega * dt), np.sinh(self.omega * dt)
        return x * ch + v * sh / self.omega + np.asarray(zmp, dtype=float), x * self.omega * sh + v * ch


def closed_loop_polynomial(kp: float, ki: float, kd: float, kc: float, omega: float) -> Vec:
    """Coefficients (5,), highest power first, of the closed-loop characteristic polynomial of eq. 4.7–4.11."""
    w2 = omega**2
    return np.array([1.0, -w2 * kd, -w2 * (1 + kp + kd * kc), -w2 * (kp * kc + ki), -w2 * ki * kc])


def pid_gains_for_poles(omega: float, poles: ArrayLike) -> tuple[float, float, float, float]:
    """Gains (K_P, K_I, K_D, K_C) that put the closed-loop poles at ``poles`` (3, Re < 0) and at −ω.

    With K_C = ω the characteristic polynomial factors as ``(s + ω)(s³ + b₂ s² + b₁ s + b₀)`` with
    ``b₂ = −ω − ω² K_D``, ``b₁ = −ω² K_P``, ``b₀ = −ω² K_I``, so any three poles (real, or a conjugate pair and
    a real one) can be placed.
    """
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if p.shape != (3,) or np.any(p.real >= 0):
        raise InputError(f"pid_gains_for_poles: expected 3 poles with negative real part, got {poles!r}")
    b = np.poly(p)
    if np.max(np.abs(b.imag)) > 1e-9 * np.max(np.abs(b)):
        raise InputError(f"pid_gains_for_poles: complex poles must come in conjugate pairs, got {poles!r}")
    _, b2, b1, b0 = b.real
    w2 = omega**2
    return float(-b1 / w2), float(-b0 / w2), float(-(b2 + omega) / w2), float(omega)


class ComZmpPid:
    """The CoM→ZMP controller of eq. 4.10–4.11, discretised with step ``dt`` [s], for any number of axes.

    ``step(com, com_velocity, com_reference)`` returns the ZMP command; per step::

        e   = K_C (r_ref − r) − ṙ                       (eq. 4.11, velocity error)
        ṗ   = K_P e + K_I Σ e Δt + K_D (e − e_prev) / Δt  (eq. 4.10)
        p  += ṗ Δt

    The ZMP starts at ``reset(zmp)`` or, by default, under the CoM of the first step (equilibrium).
    ``zmp_limits`` (lower, upper) optionally clip the command (e.g. to the support polygon's box); with
    ``anti_windup`` the integral does not advance on an axis whose command was clipped in that step.
    """

    def __init__(self, kp: float, ki: float, kd: float, kc: float, dt: float,
                 zmp_limits: tuple[ArrayLike, ArrayLike] | None = None, anti_windup: bool = False) -> None:
        if not dt > 0:
            raise InputError(f"ComZmpPid: dt must be > 0 s, got {dt}", dt=dt)
        self.kp, self.ki, self.kd, self.kc, self.dt = float(kp), float(ki), float(kd), float(kc), float(dt)
        self.anti_windup = anti_windup
        self.zmp_limits = None if zmp_limits is None else (np.asarray(zmp_limits[0], dtype=float),
                                                           np.asarray(zmp_limits[1], dtype=float))
        self.zmp: Vec | None = None
        self.zmp_rate: Vec | None = None
        self._integral: Vec | None = None
        self._error: Vec | None = None
        self._start: Vec | None = None

    def reset(self, zmp: ArrayLike | None = None) -> None:
        """Forget the integral and the last error; start the ZMP at ``zmp`` (default: under the next CoM)."""
        self._start = None if zmp is None else as_array("zmp", zmp)
        self.zmp = self.zmp_rate = self._integral = self._error = None

    def step(self, com: ArrayLike, com_velocity: ArrayLike, com_reference: ArrayLike) -> Vec:
        r = as_array("com", com)
        v = as_array("com_velocity", com_velocity)
        ref = as_array("com_reference", com_reference)
        if not (r.shape == v.shape == ref.shape):
            raise InputError(f"ComZmpPid.step: com, com_velocity and com_reference must share one shape; got "
                             f"{r.shape}, {v.shape}, {ref.shape}")
        return self.advance(r, v, ref)

    def advance(self, r: Vec, v: Vec, ref: Vec) -> Vec:
        """:meth:`step` without its input checks, for loops that check their inputs once: ``r``, ``v``, ``ref``
        must be finite float arrays of one shape."""
        error = self.kc * (ref - r) - v
        if self.zmp is None or self._integral is None or self._error is None:
            start = r.copy() if self._start is None else np.broadcast_to(self._start, r.shape).copy()
            self.zmp, self._integral, self._error = start, np.zeros_like(r), error
        integral = self._integral + error * self.dt
        self.zmp_rate = self.kp * error + self.ki * integral + self.kd * (error - self._error) / self.dt
        self._error = error
        zmp = self.zmp + self.zmp_rate * self.dt
        if self.zmp_limits is not None:
            clipped = np.clip(zmp, self.zmp_limits[0], self.zmp_limits[1])
            if self.anti_windup:
                integral = np.where(clipped != zmp, self._integral, integral)
            zmp = clipped
        self._integral = integral
        self.zmp = zmp
        return zmp.copy()
