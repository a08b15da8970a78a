"""The ZMP-based CoM loop of ch. 4.3 closed around the simulated robot, along the punch's CoM line.

Per control step Δt, in the line coordinate ``s`` (distance from the start CoM along ``u``):

1. **Reference** (the policy's output is the CoM velocity reference, ch. 4.5.1): ``s_ref += a Δt``, held within
   ± ``com_range``.
2. **Objective ZMP** by the inverted-pendulum PID (eq. 4.10–4.11, :class:`ComZmpPid`) on the *commanded* CoM
   ``s = s_c``: ``e = a + K_C (s_ref − s) − ṡ``, ``ṗ_o = K_P e + K_I ∫e + K_D ė``, ``p_o`` clipped to
   ± ``zmp_range`` (inside the support polygon along the line), the integral held while clipped (anti-windup).
   Not on the measured CoM: it lags the command by about 0.15 s as the robot rocks on its soles, and with it the
   loop was unstable even standing still.
3. **ZMP compensation** (eq. 4.3–4.6, :func:`compensation_step`): the commanded CoM ``s_c`` moves as the inverted
   pendulum on the objective ZMP, ``s̈_c = ω² ((s_c − p_o) + k (p − p_o))``, in eq. 4.3's central-difference
   form with ``Δr`` counted from the objective ZMP; ``p`` is the ZMP *measured* from the sole contact forces
   and ``k`` (``zmp_feedback``, 1 = the printed law) scales its error. The CoM velocity command is
   ``(s_c,i+1 − s_c,i) / Δt`` (eq. 4.5–4.6); the whole-body controller (eq. 4.15) distributes it.

Reading of eq. 4.3 (the text does not define ``Δr``'s origin): with ``Δr = s_c − p_o`` and ``e = p − p_o`` it is
``Δr̈ = ω² (Δr + e)``. Without the measured error this is the pendulum whose cart-table ZMP (eq. B.9,
``s − s̈/ω²``) *is* ``p_o``; the measured error accelerates the CoM towards where the real ZMP lags, so that "the
robot can be regarded as an inverted pendulum with its supporting point at the objective ZMP" (ch. 4.3.1).
The PID's poles are placed by :func:`pid_gains_for_poles` (three at ``−pole_ratio · ω``, one at ``−ω``). One
guard the text does not have: the commanded CoM is clipped at ± (``com_range`` + ``com_margin``), because once
the objective ZMP saturates no ZMP inside the support polygon can hold the pendulum.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.control.com_pid import lip_omega, pid_gains_for_poles
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.control.zmp_compensation import compensation_gain, compensation_update
from pipeline.errors import InputError
from plugins.punch.options import ZmpLoopConfig


class ZmpComLoop:
    """State of the loop for one episode (module docstring); :meth:`step` returns the CoM speed command.

    The PID runs on Python floats: :meth:`pipeline.control.com_pid.ComZmpPid.advance` (anti-windup, the ZMP
    starting at 0) on this one axis, the same operations in the same order, so bit-for-bit its result without
    its per-step array operations."""

    def __init__(self, settings: ZmpLoopConfig, com_height: float, dt: float, com_range: float) -> None:
        self.settings = settings
        self.omega = omega = lip_omega(com_height)
        self.dt = float(dt)
        self.com_range = float(com_range)
        kp, ki, kd, kc = pid_gains_for_poles(omega, [-settings.pole_ratio * omega] * 3)
        self.gains = (float(kp), float(ki), float(kd), float(kc))
        """(K_P, K_I, K_D, K_C) of the PID (eq. 4.10–4.11)."""
        self.zmp_range = float(settings.zmp_range)
        self.gain = compensation_gain(GRAVITY, 1.0, com_height, dt)  # K = f_z Δt² / (M h) with f_z = M g
        self.reset()

    def reset(self) -> None:
        self.reference = 0.0
        self.command = 0.0
        self.command_prev = 0.0
        self.objective = 0.0
        self._integral = 0.0
        self._error: float | None = None

    def _pid(self, r: float, v: float, ref: float) -> float:
        """The objective ZMP: eq. 4.10–4.11 as ``ComZmpPid.advance`` (class docstring), clipped to ± zmp_range."""
        kp, ki, kd, kc = self.gains
        dt = self.dt
        error = kc * (ref - r) - v
        previous = error if self._error is None else self._error
        integral = self._integral + error * dt
        rate = kp * error + ki * integral + kd * (error - previous) / dt
        self._error = error
        zmp = self.objective + rate * dt
        clipped = min(max(zmp, -self.zmp_range), self.zmp_range)
        if clipped == zmp:  # anti-windup: the integral holds while the command is clipped
            self._integral = integral
        return clipped

    def step(self, action: float, zmp: float | None) -> float:
        """CoM speed [m/s] along the line for this control step, from the policy's speed ``action`` and the
        measured ZMP ``zmp`` [m] along the line (None without sole contact: the objective ZMP is used)."""
        if not math.isfinite(action):
            raise InputError(f"[punch] zmp loop: the policy's CoM speed must be finite, got {action}", action=action)
        dt = self.dt
        self.reference = min(max(self.reference + action * dt, -self.com_range), self.com_range)
        feedforward = action if -self.com_range < self.reference < self.com_range else 0.0
        velocity = (self.command - self.command_prev) / dt
        # eq. 4.10–4.11 with the policy's speed as feedforward: e = a + K_C (s_ref − s) − ṡ (the loop's own
        # finite state, so the PID's and the compensation's input checks are skipped: same arithmetic)
        p_o = self._pid(self.command, velocity - feedforward, self.reference)
        self.objective = p_o
        measured = p_o if zmp is None or not math.isfinite(zmp) else float(zmp)
        shaped = p_o + self.settings.zmp_feedback * (measured - p_o)
        new = p_o + float(compensation_update(shaped, p_o, self.command - p_o, self.command_prev - p_o, self.gain))
        limit = self.com_range + self.settings.com_margin
        if abs(new) > limit:  # the pendulum left what the clipped ZMP can hold: stop at the edge
            new = float(np.clip(new, -limit, limit))
        speed = (new - self.command) / dt
        self.command_prev, self.command = self.command, new
        return speed
