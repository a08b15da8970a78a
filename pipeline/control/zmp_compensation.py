"""ZMP compensation: move the CoM so that the measured ZMP returns to the objective ZMP (eq. 4.1–4.6).

After Nagasaka (2000), for a mass-concentrated model the horizontal CoM correction ``Δr`` obeys, per axis
x and y (eq. 4.3–4.4)::

    Δr_{i+1} = K (r^ZMP − r^OZMP) + Δr_i + (Δr_i − Δr_{i−1}) + K Δr_i,      K = f_z Δt² / (M (r_z^CoM − r_z^OZMP))

i.e. the central-difference form of ``Δr̈ = ω² (Δr + e)`` with ``e = r^ZMP − r^OZMP`` and ``ω² = f_z / (M h)``:
adding ``Δr`` to the CoM shifts the cart-table ZMP (eq. B.9) by ``Δr − Δr̈/ω² = −e``, onto the objective ZMP.
The commanded CoM velocity is ``ṙ^CoM ≈ Δr_{i+1} / Δt`` (eq. 4.5–4.6).

The dissertation prints ``K = f_z Δt² / (r_z^CoM − r_z^OZMP)``; that is only dimensionless if ``f_z`` is the
vertical force per unit mass. Here ``K`` divides by the mass (``mass=1`` gives the printed formula).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.control._arrays import as_array
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError

Vec = NDArray[np.float64]


def compensation_gain(vertical_force: float, mass: float, com_height: float, dt: float) -> float:
    """K = f_z Δt² / (M (r_z^CoM − r_z^OZMP)) (dimensionless, = ω² Δt²) of eq. 4.3–4.4.

    ``vertical_force`` [N] acts on the CoM (``M (z̈ + g)``), ``com_height`` [m] is ``r_z^CoM − r_z^OZMP``.
    """
    if not (vertical_force > 0 and mass > 0 and com_height > 0 and dt > 0):
        raise InputError("compensation_gain: vertical force, mass, CoM height above the objective ZMP and dt must "
                         f"all be > 0; got f_z={vertical_force}, M={mass}, h={com_height}, dt={dt}",
                         vertical_force=vertical_force, mass=mass, com_height=com_height, dt=dt)
    return float(vertical_force * dt**2 / (mass * com_height))


def compensation_step(zmp: ArrayLike, objective_zmp: ArrayLike, delta: ArrayLike, delta_prev: ArrayLike,
                      gain: float) -> Vec:
    """Δr_{i+1} (eq. 4.3–4.4) from the measured and objective ZMP and the last two corrections (same shape)."""
    p = as_array("zmp", zmp)
    po = as_array("objective_zmp", objective_zmp)
    d = as_array("delta", delta)
    d_prev = as_array("delta_prev", delta_prev)
    if not (p.shape == po.shape == d.shape == d_prev.shape):
        raise InputError(f"compensation_step: zmp, objective_zmp, delta and delta_prev must share one shape; got "
                         f"{p.shape}, {po.shape}, {d.shape}, {d_prev.shape}")
    return np.asarray(compensation_update(p, po, d, d_prev, gain))


def compensation_update(zmp: Vec | float, objective_zmp: Vec | float, delta: Vec | float, delta_prev: Vec | float,
                        gain: float) -> Vec | float:
    """:func:`compensation_step` without its input checks (float arrays or floats of one shape), for loops."""
    return gain * (zmp - objective_zmp) + delta + (delta - delta_prev) + gain * delta


def compensation_velocity(delta_next: ArrayLike, dt: float) -> Vec:
    """Desired CoM velocity ṙ^CoM ≈ Δr_{i+1} / Δt [m/s] (eq. 4.5–4.6)."""
    if not dt > 0:
        raise InputError(f"compensation_velocity: dt must be > 0 s, got {dt}", name="dt")
    return as_array("delta_next", delta_next) / dt


@dataclass
class ZmpCompensator:
    """Eq. 4.3–4.6 with its state (the last two corrections), for the x and y axes.

    ``step`` takes the measured ZMP (2,), the objective ZMP (2,), the CoM height above the objective ZMP [m]
    and optionally the vertical force on the CoM [N] (default ``M g``), and returns the desired horizontal
    CoM velocity (2,) [m/s]. The correction itself is :attr:`delta`.
    """

    mass: float
    dt: float
    gravity: float = GRAVITY
    delta: Vec = field(init=False)
    delta_prev: Vec = field(init=False)

    def __post_init__(self) -> None:
        if not (self.mass > 0 and self.dt > 0):
            raise InputError(f"ZmpCompensator: mass and dt must be > 0, got mass={self.mass}, dt={self.dt}")
        self.reset()

    def reset(self) -> None:
        self.delta = np.zeros(2)
        self.delta_prev = np.zeros(2)

    def step(self, zmp: ArrayLike, objective_zmp: ArrayLike, com_height: float,
             vertical_force: float | None = None) -> Vec:
        f_z = self.mass * self.gravity if vertical_force is None else vertical_force
        gain = compensation_gain(f_z, self.mass, com_height, self.dt)
        new = compensation_step(np.asarray(zmp, dtype=float).reshape(2), np.asarray(objective_zmp).reshape(2),
                                self.delta, self.delta_prev, gain)
        self.delta_prev, self.delta = self.delta, new
        return compensation_velocity(new, self.dt)
