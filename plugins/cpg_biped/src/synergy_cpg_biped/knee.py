"""Knee state machine (Fig. 3.4) with the 0.03 s low-pass filter on its targets (ch. 3.5.2, 3.6).

Fig. 3.4 itself is a drawing the text does not reproduce; the text gives four target angles θ_1..θ_4
(32°, 16°, 15°, 7.5°), the threshold b = 8.6° on the hip-angle difference (conditions θ^l − θ^r < b and
θ^r − θ^l < b) and the foot switches. Our reading, per leg s with the other leg o and Δ_s = θ_hip^s − θ_hip^o:

    LIFT   (θ_1 = 32°, flex for clearance)  ──[ Δ_s > −b, i.e. θ^o − θ^s < b ]──▶  SWING
    SWING  (θ_2 = 16°, reach for touch-down) ──[ own foot switch closes ]───────▶  STANCE
    LIFT   ──[ own foot switch closes ]──▶  STANCE (an early touch-down)
    STANCE (θ_3 = 15°, take the weight)    ──[ Δ_s < b, i.e. θ^s − θ^o < b ]───▶  PUSH
    PUSH   (θ_4 = 7.5°, near straight)      ──[ other foot touches down and Δ_s < 0 ]──▶  LIFT

Foot switch events are rising edges (open → closed). The initial posture of ch. 3.5.3 (left knee 20.5°, ahead;
right knee 0°, behind) starts the left leg in SWING and the right leg in PUSH.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

DEG = math.pi / 180.0


class Phase(IntEnum):
    """The knee state machine's phases (Fig. 3.4), in the order a stride passes through them."""

    LIFT = 0
    SWING = 1
    STANCE = 2
    PUSH = 3


@dataclass(frozen=True)
class KneeParams:
    """State-machine parameters of ch. 3.5.2 [rad]."""

    theta1: float = 32.0 * DEG
    theta2: float = 16.0 * DEG
    theta3: float = 15.0 * DEG
    theta4: float = 7.5 * DEG
    b: float = 8.6 * DEG
    filter_tau: float = 0.03
    """[s] time constant of the low-pass filter on the knee targets (ch. 3.6)."""

    def target(self, phase: Phase) -> float:
        return (self.theta1, self.theta2, self.theta3, self.theta4)[int(phase)]


class KneeStateMachine:
    """Both knees' phases, filtered targets and the foot-switch edge detection.

    The state lives in four small arrays (``phase_array``, ``filter_array``, ``contact_array``, ``touchdown_array``)
    that the compiled control step (:func:`synergy_cpg_biped.compiled.knee_update`) updates in place; the list
    properties below read and write them. :meth:`update` is the reference implementation.
    """

    def __init__(self, params: KneeParams | None = None) -> None:
        self.params = params or KneeParams()
        self.phase_array = np.zeros(2, dtype=np.int64)
        self.filter_array = np.zeros(2)
        self.contact_array = np.zeros(2, dtype=np.int64)
        self.touchdown_array = np.zeros(2, dtype=np.int64)
        self.reset()

    def coefficients(self) -> NDArray[np.float64]:
        """[θ_1, θ_2, θ_3, θ_4, b, filter τ] for the compiled step."""
        p = self.params
        return np.array([p.theta1, p.theta2, p.theta3, p.theta4, p.b, p.filter_tau])

    @property
    def phases(self) -> list[Phase]:
        return [Phase(int(x)) for x in self.phase_array]

    @phases.setter
    def phases(self, value: list[Phase]) -> None:
        self.phase_array[:] = [int(x) for x in value]

    @property
    def filtered(self) -> list[float]:
        return [float(x) for x in self.filter_array]

    @filtered.setter
    def filtered(self, value: list[float]) -> None:
        self.filter_array[:] = value

    @property
    def contacts(self) -> list[bool]:
        return [bool(x) for x in self.contact_array]

    @contacts.setter
    def contacts(self, value: list[bool]) -> None:
        self.contact_array[:] = [int(bool(x)) for x in value]

    @property
    def touchdowns(self) -> list[int]:
        return [int(x) for x in self.touchdown_array]

    def reset(self, phases: tuple[Phase, Phase] = (Phase.SWING, Phase.PUSH),
              filtered: tuple[float, float] | None = None, contacts: tuple[bool, bool] = (False, True)) -> None:
        self.phases = list(phases)
        p = self.params
        self.filtered = list(filtered) if filtered is not None else [p.target(phases[0]), p.target(phases[1])]
        self.contacts = list(contacts)
        self.touchdown_array[:] = 0

    def update(self, hip_l: float, hip_r: float, contact_l: bool, contact_r: bool, dt: float) -> tuple[float, float]:
        """Apply the transitions for the current hip angles and foot switches; returns the filtered knee targets."""
        p = self.params
        ph = self.phases
        hips = (hip_l, hip_r)
        new = (contact_l, contact_r)
        old = self.contacts
        down = (new[0] and not old[0], new[1] and not old[1])
        self.contacts = [contact_l, contact_r]
        for s in (0, 1):
            o = 1 - s
            delta = hips[s] - hips[o]
            if ph[s] == Phase.LIFT:
                if down[s]:
                    ph[s] = self._touchdown(s)
                elif delta > -p.b:
                    ph[s] = Phase.SWING
            elif ph[s] == Phase.SWING:
                if down[s]:
                    ph[s] = self._touchdown(s)
            elif ph[s] == Phase.STANCE:
                if delta < p.b:
                    ph[s] = Phase.PUSH
            elif down[o] and delta < 0.0:
                ph[s] = Phase.LIFT
        self.phases = ph
        k = dt / (p.filter_tau + dt)
        f = self.filter_array
        f[0] += k * (p.target(ph[0]) - f[0])
        f[1] += k * (p.target(ph[1]) - f[1])
        return float(f[0]), float(f[1])

    def _touchdown(self, s: int) -> Phase:
        self.touchdown_array[s] += 1
        return Phase.STANCE
