"""One read of the punch scene's contacts per physics state (issue #24): what the episode loop asks of them.

:meth:`ContactPass.read` classifies the active contacts and, when asked, gathers the sole contact forces for the
measured ZMP, in one compiled call (:func:`classify`, numba) on MuJoCo's contact arrays. Its figures are bit-for-bit
those of the per-contact Python loops it replaces: ``Simulation.touching`` (left sole, right sole, another robot geom
touching the environment), :meth:`~plugins.punch.scene.PunchSimulation.ball_touched` and ``Simulation.zmp``: each
sole contact's force as ``mj_contactForce`` decodes it from the constraint forces (the pyramid's facets summed in
order for the normal force, their differences times the friction for the tangential ones; an elliptic cone's
forces as they are), turned to the world by its frame as NumPy's 3 × 3 product does, and the ZMP's sums in NumPy's
(pairwise) order of :func:`~pipeline.control.zmp.zmp_from_contact_forces`. The environment reads once after each
block of physics steps and uses the result until the next block, instead of one loop per question.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from plugins.punch.scene import PunchSimulation

Vec = NDArray[np.float64]

MIN_NORMAL_FORCE = 1e-6
"""[N] below this total normal force there is no ZMP (``zmp_from_contact_forces``' default)."""


@njit(cache=True)
def _numpy_sum(a: Vec, n: int) -> float:
    """``a[:n].sum()`` in NumPy's order: sequential below 8 terms, else eight interleaved partial sums added
    pairwise, then the remainder (NumPy's pairwise summation for up to 128 terms; beyond, halves recursively)."""
    if n < 8:
        s = 0.0
        for i in range(n):
            s += a[i]
        return s
    if n > 128:
        half = (n // 2) - (n // 2) % 8
        return _numpy_sum(a, half) + _numpy_sum(a[half:], n - half)
    r = a[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += a[i + j]
        i += 8
    s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        s += a[i]
        i += 1
    return s


@njit(cache=True)
def classify(geom1: NDArray[np.int32], geom2: NDArray[np.int32], robot: NDArray[np.bool_], side: NDArray[np.int64],
             ball: int, want_zmp: bool, pyramidal: bool, efc_force: Vec, efc_address: NDArray[np.int32],
             dim: NDArray[np.int32], friction: Vec, frame: Vec, pos: Vec) -> tuple[bool, bool, bool, bool, float,
                                                                                    float]:
    """(left, right, other, ball touched, ZMP x, ZMP y) of the contacts (module docstring); the ZMP is NaN without
    sole contact, below :data:`MIN_NORMAL_FORCE` or when not wanted."""
    n = geom1.shape[0]
    left = right = other = touched = False
    xs = np.empty(n)
    ys = np.empty(n)
    fz = np.empty(n)
    k = 0
    for i in range(n):
        g1, g2 = geom1[i], geom2[i]
        touched = touched or g1 == ball or g2 == ball
        first = robot[g1]
        if first and robot[g2]:
            continue  # a self-contact
        s = side[g1] if first else side[g2]
        if s < 0:
            other = True
            continue
        if s == 0:
            left = True
        else:
            right = True
        if not want_zmp:
            continue
        f0 = f1 = f2 = 0.0  # the contact-frame force as mj_contactForce decodes it
        adr = efc_address[i]
        if adr >= 0:
            d = dim[i]
            if not pyramidal:
                f0 = efc_force[adr]
                f1 = efc_force[adr + 1] if d > 1 else 0.0
                f2 = efc_force[adr + 2] if d > 2 else 0.0
            elif d == 1:
                f0 = efc_force[adr]
            else:
                for j in range(2 * (d - 1)):
                    f0 += efc_force[adr + j]
                f1 = (efc_force[adr] - efc_force[adr + 1]) * friction[i, 0]
                if d > 2:
                    f2 = (efc_force[adr + 2] - efc_force[adr + 3]) * friction[i, 1]
        # world force on geom2 from geom1 (frame rows are the axes), negated when the robot's geom is geom1
        w = frame[i]
        wx = w[0] * f0 + w[3] * f1 + w[6] * f2
        wy = w[1] * f0 + w[4] * f1 + w[7] * f2
        wz = w[2] * f0 + w[5] * f1 + w[8] * f2
        if first:
            wx, wy, wz = -wx, -wy, -wz
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2] - 0.0
        xs[k] = px * wz - pz * wx
        ys[k] = py * wz - pz * wy
        fz[k] = wz
        k += 1
    if k == 0:
        return left, right, other, touched, math.nan, math.nan
    total = _numpy_sum(fz, k)
    if total < MIN_NORMAL_FORCE:
        return left, right, other, touched, math.nan, math.nan
    return left, right, other, touched, _numpy_sum(xs, k) / total, _numpy_sum(ys, k) / total


@dataclass(frozen=True)
class Contacts:
    """The contacts of one physics state."""

    left: bool
    """The left sole touches the environment."""
    right: bool
    """The right sole touches it."""
    other: bool
    """A robot geom other than the soles touches it (a fall)."""
    ball_touched: bool
    """The ball touches a robot geom."""
    zmp: Vec
    """(2,) [m] the measured ZMP of the sole contact forces; NaN without sole contact or when not asked for."""


class ContactPass:
    """Reads :class:`Contacts` from ``sim``'s live data (module docstring)."""

    def __init__(self, sim: PunchSimulation) -> None:
        m = sim.model
        feet = sim.robot.description.feet
        soles = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
                 for name in (feet.left_sole_geom, feet.right_sole_geom)]
        # as Simulation: every geom outside the world body is the robot's (the ball's too)
        self._robot = np.asarray(m.geom_bodyid != 0, dtype=np.bool_)
        self._side = np.array([soles.index(g) if g in soles else -1 for g in range(m.ngeom)], dtype=np.int64)
        """Per geom: 0 the left sole, 1 the right sole, -1 any other."""
        self._ball = int(sim.ball_geom)
        self._pyramidal = int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        self._sim = sim

    def read(self, zmp: bool = True) -> Contacts:
        """The :class:`Contacts` of the live data now; ``zmp=False`` skips the forces (``zmp`` is then NaN)."""
        d = self._sim.data
        c = d.contact
        left, right, other, touched, x, y = classify(c.geom1, c.geom2, self._robot, self._side, self._ball, zmp,
                                                     self._pyramidal, d.efc_force, c.efc_address, c.dim, c.friction,
                                                     c.frame, c.pos)
        return Contacts(left, right, other, touched, np.array([x, y]))
