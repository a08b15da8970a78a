"""Leg stiffness feedback of a footstep walk: the leg servos made stiffer than the single-support pendulum.

In single support the whole robot leans on one ankle like an inverted pendulum whose gravity stiffness is
``m g z_c`` [N·m/rad] (mass, CoM height of the plan). A position servo of stiffness ``k_p`` at or below that holds
the lean only marginally: on G1 (33.3 kg, z_c 0.615 m: 201 N·m/rad; ankle roll k_p 200, pitch 300) the stance
leg's joints deflect 0.1-0.15 rad from the plan in the first single support and the robot falls over the stance
foot's edge; on HOAP-2 (7.2 kg, z_c 0.246 m: 17 N·m/rad; k_p 60) the servos are 3.4 times stiffer than that.

Every ``period`` [s] (1 ms, every physics step of the executor's default) this feedback measures the leg joints'
angles ``q`` and sends the offset

    Δu = inner(t) − g ⊙ (q − q_des(t) − inner(t)),     g_j = max(0, ratio · m g z_c / k_p,j − 1)

where ``q_des`` are the planned angles (the servo targets without their compliance offsets), ``inner`` the
offset of the wrapped feedback (the CoM feedback, :class:`pipeline.planning.com_feedback.ComFeedback`, or none;
called at its own period, 5 ms, its offset ramped in between as the playback would), and ``ratio`` the wanted
stiffness over ``m g z_c``: each leg joint then resists a deflection from its planned
(and fed back) angle with ``(1 + g_j) k_p ≥ ratio · m g z_c``. Joints that are already that stiff get
``g_j = 0``; with ``ratio = 0`` every ``g_j`` is 0 and the feedback is the wrapped one unchanged. The other
joints (waist, arms) get no stiffness term. The gains come from the robot's mass, the plan's CoM height and
the servos' ``k_p`` (MuJoCo's actuators), so one ``ratio`` serves any robot.

The default (``leg_stiffness = "auto"``, :func:`auto_gains`) boosts only the leg joints whose servos are softer
than ``AUTO_THRESHOLD`` times the pendulum, to ``AUTO_RATIO`` times it: HOAP-2's leg servos are 3.5 times its
pendulum and walk both shared walks as they are (no joint boosted, its walks unchanged); G1's are 0.75-2 times
and fall without the boost (models/g1/README.md, "Footstep walking", has the ratios that walk). At a 5 ms period
(the CoM feedback's) G1 walked only with ratios 4-6 (5-6 at lead-in 0.5 s), falling at 7 and above: the delay, not
the gain, limited it; at 1 ms it walks with 5-30.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError
from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation

Vec = NDArray[np.float64]

AUTO_THRESHOLD = 3.0
"""``leg_stiffness = "auto"``: leg joints with ``k_p >= AUTO_THRESHOLD · m g z_c`` are left as they are (HOAP-2: 3.5;
G1: 0.75-2, which fall without the boost)."""
AUTO_RATIO = 8.0
"""``leg_stiffness = "auto"``: the softer leg joints are made this many times the pendulum's stiffness (G1, lead-in
0.5 s: the BVH walk walks with 5-30 and the PiG walk with 3-30, slip lowest at 8 / 5; 4 falls on the BVH walk)."""


def stiffness_gains(robot: Robot, kp: Vec, com_height: float, ratio: float) -> Vec:
    """(n,) the gains ``g_j`` of the module docstring: nonzero only for the robot's ``legs`` group."""
    if not (np.isfinite(ratio) and ratio >= 0):
        raise InputError(f"leg stiffness ratio = {ratio}: must be a finite number >= 0 (0: off)", ratio=ratio)
    need = ratio * robot.mass * GRAVITY * com_height / np.asarray(kp, dtype=float)
    legs = np.zeros(robot.n, dtype=bool)
    legs[[robot.joint_names.index(j) for j in robot.joint_group("legs")]] = True
    return np.where(legs, np.maximum(need - 1.0, 0.0), 0.0)


def auto_gains(robot: Robot, kp: Vec, com_height: float) -> Vec:
    """(n,) ``g_j`` of ``leg_stiffness = "auto"``: ``AUTO_RATIO`` for the leg joints softer than ``AUTO_THRESHOLD``
    times the pendulum, 0 for the others (all zeros for a robot whose leg servos are stiff enough)."""
    soft = np.asarray(kp, dtype=float) < AUTO_THRESHOLD * robot.mass * GRAVITY * com_height
    return np.where(soft, stiffness_gains(robot, kp, com_height, AUTO_RATIO), 0.0)


@dataclass
class LegStiffness:
    """The feedback of the module docstring around ``inner``, for planned angles ``desired`` at ``rate`` [Hz]."""

    rate: float
    """[Hz] the plan's frame rate."""
    desired: Vec
    """(T, n) [rad] the planned joint angles."""
    gains: Vec
    """(n,) ``g_j`` (:func:`stiffness_gains`)."""
    inner: Callable[[Simulation, float], Vec] | None = None
    """The wrapped feedback (its offset is added, and the stiffness term holds the joints at plan + it)."""
    period: float = 0.001
    """[s] how often it is called (the stiffness term is recomputed at every call)."""
    inner_period: float = 0.005
    """[s] how often the wrapped feedback is called (its own ``period`` when it has one), its offset ramped linearly
    from the previous one over the following ``inner_period`` as the playback ramps a feedback's offsets."""

    def __post_init__(self) -> None:
        if self.inner is not None:
            self.inner_period = float(getattr(self.inner, "period", self.inner_period))
        self._inner: tuple[Vec, Vec] = (np.zeros(len(self.gains)), np.zeros(len(self.gains)))
        self._inner_at = -np.inf

    def _inner_offset(self, sim: Simulation, t: float) -> Vec:
        """The wrapped feedback's offset at ``t``: recomputed once ``inner_period`` has passed, ramped between."""
        if self.inner is None:
            return self._inner[1]
        if t >= self._inner_at + self.inner_period - 1e-9:
            self._inner = (self._inner[1], np.asarray(self.inner(sim, t), dtype=float))
            self._inner_at = t
        previous, now = self._inner
        ramp = min((t - self._inner_at + self.period) / self.inner_period, 1.0)
        return previous + (now - previous) * ramp

    def __call__(self, sim: Simulation, t: float) -> Vec:
        """(n,) [rad] the offset to add to the servo targets at time ``t`` [s] of ``sim``."""
        inner = self._inner_offset(sim, t)
        x = min(max(t * self.rate, 0.0), len(self.desired) - 1.0)
        k = min(int(x), len(self.desired) - 2)
        a = x - k
        planned = (1.0 - a) * self.desired[k] + a * self.desired[k + 1]
        return np.asarray(inner - self.gains * (sim.joint_pos() - planned - inner))

    def stats(self) -> dict[str, float | None]:
        """The wrapped feedback's stats (when it has any) and the largest gain."""
        inner = getattr(self.inner, "stats", None)
        out: dict[str, float | None] = dict(inner()) if callable(inner) else {}
        out["leg_stiffness_gain_max"] = float(self.gains.max()) if len(self.gains) else 0.0
        return out
