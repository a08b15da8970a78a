"""Balance feedback of a footstep walk while it plays: the CoM moved from its measured divergent component.

The footstep plan (:mod:`pipeline.planning.footstep_plan`) is open loop: its CoM and its servo targets assume
the robot follows them. Every ``period`` [s] of the playback this feedback measures the robot's CoM ``c`` and
CoM velocity ``ċ`` (MuJoCo's whole-robot subtree) relative to the soles that carry the plan's load (the
measured minus the planned sole positions, weighted by the plan's load share of each sole,
:func:`pipeline.planning.footstep_plan.load_share`, which moves smoothly from one sole to the other in double
support; so a step that landed off its footstep does not count as a CoM error), and compares the divergent
component of motion (the capture point) with the plan's::

    ω = sqrt(g / z_c),   e = (c − c_ref) + k_v (ċ − ċ_ref) / ω        (horizontal, [m])

and commands the horizontal CoM shift ``Δc = −gain · e``, clipped to ``max_shift`` per axis, through the
plan's first-order whole-body IK (:meth:`pipeline.control.walk_ik.WalkIK.com_sensitivity`: the joint change
that moves the CoM relative to both soles at constant height and base orientation). The servo targets of the
next ``period`` are the planned ones plus that joint change. A CoM running ahead of the plan (towards a sole's
edge) thus makes the legs pull it back, which shifts the contact ZMP towards that edge and decelerates the CoM
before the foot rolls over it (the capture-point feedback of Englsberger et al., IROS 2011, with the servo-driven
CoM as the actuator). ``gain`` is dimensionless and the velocity is scaled by ``ω`` from the plan's CoM
height, so one default serves robots of any size. ``gain = 0`` plays the plan open loop. With ``k_v = 1``
``e`` is the capture-point error; the default ``k_v = 0.5`` weighs the velocity less: on HOAP-2 ``k_v = 2``
makes the loop itself unstable (both shared walks fall), ``k_v = 1`` raises the stance foot slip from 2.0 to
5.6 mm on the PiG walk, ``k_v = 0.5`` leaves it at 2.2 mm and the ZMP inside the support 98.8 % of the time
(open loop 98.4 %).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError
from pipeline.robot.simulation import Simulation

Vec = NDArray[np.float64]


@dataclass
class ComFeedback:
    """The feedback of the module docstring for one plan sampled at ``rate`` [Hz]; call it every ``period``."""

    rate: float
    """[Hz] the plan's frame rate."""
    com: Vec
    """(T, 3) [m] planned CoM (constant height)."""
    sole_pos: Vec
    """(T, 2, 3) [m] planned left and right sole positions."""
    share: Vec
    """(T,) the right sole's share of the plan's load (the left one carries the rest)."""
    sensitivity: Vec
    """(T, n, 2) [rad/m] joint change per metre of horizontal CoM shift."""
    gain: float = 1.5
    """Dimensionless gain on the error ``e`` (0: open loop)."""
    velocity_weight: float = 0.5
    """``k_v``: weight of the velocity error (scaled by ``1 / ω``) in ``e``; 1: the capture point."""
    max_shift: float = 0.05
    """[m] the commanded CoM shift is clipped to this per axis."""
    period: float = 0.005
    """[s] how often the CoM is measured and the shift recomputed."""
    errors: list[float] = field(default_factory=list)
    """[m] the norm of ``e`` at every update (for the stats)."""

    def __post_init__(self) -> None:
        if not (self.gain >= 0 and self.velocity_weight >= 0 and self.max_shift > 0 and self.period > 0
                and self.rate > 0):
            raise InputError(f"ComFeedback: gain and velocity_weight must be >= 0, max_shift, period and rate > 0; "
                             f"got gain={self.gain}, velocity_weight={self.velocity_weight}, "
                             f"max_shift={self.max_shift}, period={self.period}, rate={self.rate}")
        self.omega = float(np.sqrt(GRAVITY / self.com[0, 2]))
        self.com_vel = np.gradient(self.com, 1.0 / self.rate, axis=0)
        self._base: int | None = None

    def __call__(self, sim: Simulation, t: float) -> Vec:
        """(n,) [rad] the joint offset to add to the servo targets from time ``t`` [s] of ``sim``'s state (synced
        first: positions, CoM and velocities are those of ``sim.data`` now)."""
        k = min(max(round(t * self.rate), 0), len(self.com) - 1)
        if self.gain == 0:
            return np.zeros(self.sensitivity.shape[1])
        m, d = sim.model, sim.data
        if self._base is None:
            self._base = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, sim.robot.description.base_body))
        sim.sync()
        mujoco.mj_subtreeVel(m, d)
        moved = sim.sole_positions()[:, :2] - self.sole_pos[k, :, :2]
        anchor = (1.0 - self.share[k]) * moved[0] + self.share[k] * moved[1]
        error = (d.subtree_com[self._base, :2] - anchor - self.com[k, :2]) \
            + self.velocity_weight * (d.subtree_linvel[self._base, :2] - self.com_vel[k, :2]) / self.omega
        self.errors.append(float(np.linalg.norm(error)))
        shift = np.clip(-self.gain * error, -self.max_shift, self.max_shift)
        return np.asarray(self.sensitivity[k] @ shift)

    def stats(self) -> dict[str, float | None]:
        """The error ``e`` over the updates so far: RMS and largest norm [m] (None before any update)."""
        if not self.errors:
            return {"feedback_com_error_rms_m": None, "feedback_com_error_max_m": None}
        err = np.array(self.errors)
        return {"feedback_com_error_rms_m": float(np.sqrt(np.mean(err**2))),
                "feedback_com_error_max_m": float(err.max())}
