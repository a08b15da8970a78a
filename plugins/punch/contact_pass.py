"""One read of the punch scene's contacts per physics state (issue #24): what the episode loop asks of them.

:meth:`ContactPass.read` classifies the active contacts at once (NumPy on the geom ids) and, when asked, gathers the
sole contact forces for the measured ZMP. Its figures are bit-for-bit those of the per-contact Python loops it
replaces: ``Simulation.touching`` (left sole, right sole, another robot geom touching the environment),
:meth:`~plugins.punch.scene.PunchSimulation.ball_touched` and ``Simulation.zmp`` (the same ``mj_contactForce``
per sole contact, the same rotation to the world as a batched product of the same 3 × 3 matrices, the same
:func:`~pipeline.control.zmp.zmp_from_contact_forces`). The environment reads once after each block of physics
steps and uses the result until the next block, instead of one loop per question.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from pipeline.control.zmp import zmp_from_contact_forces
from plugins.punch.scene import PunchSimulation

Vec = NDArray[np.float64]

NO_ZMP: Vec = np.full(2, np.nan)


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
        self._robot: list[bool] = (np.asarray(m.geom_bodyid) != 0).tolist()
        self._side: list[int] = [soles.index(g) if g in soles else -1 for g in range(m.ngeom)]
        """Per geom: 0 the left sole, 1 the right sole, -1 any other."""
        self._ball = sim.ball_geom
        self._sim = sim
        self._force6 = np.zeros(6)

    def read(self, zmp: bool = True) -> Contacts:
        """The :class:`Contacts` of the live data now; ``zmp=False`` skips the forces (``zmp`` is then NaN)."""
        contact = self._sim.data.contact
        robot, sides, ball = self._robot, self._side, self._ball
        touching = [False, False]
        other = touched = False
        rows: list[int] = []
        flip: list[bool] = []
        for i, (g1, g2) in enumerate(zip(contact.geom1.tolist(), contact.geom2.tolist(), strict=True)):
            touched = touched or g1 == ball or g2 == ball
            first = robot[g1]
            if first and robot[g2]:
                continue  # a self-contact
            side = sides[g1 if first else g2]
            if side < 0:
                other = True
                continue
            touching[side] = True
            rows.append(i)
            flip.append(first)
        left, right = touching
        if not zmp or not rows:
            return Contacts(left, right, other, touched, NO_ZMP)
        return Contacts(left, right, other, touched, self._zmp(rows, flip))

    def _zmp(self, rows: list[int], flip: list[bool]) -> Vec:
        """The ZMP of the sole contacts ``rows`` (``flip``: the robot's geom is geom1, the force is negated), as
        ``Simulation._sole_forces`` and ``zmp_from_contact_forces`` compute it."""
        m, d = self._sim.model, self._sim.data
        force6 = self._force6
        local = np.empty((len(rows), 3))
        for k, i in enumerate(rows):
            mujoco.mj_contactForce(m, d, i, force6)
            local[k] = force6[:3]
        contact = d.contact
        frames = contact.frame[rows].reshape(-1, 3, 3)
        # the force in the contact frame acts on geom2 from geom1; frame rows are the axes (world)
        world = np.matmul(frames.transpose(0, 2, 1), local[:, :, None])[:, :, 0]
        world[flip] *= -1.0
        return zmp_from_contact_forces(contact.pos[rows], world)
