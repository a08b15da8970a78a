"""Matsuoka neural oscillator with four neurons on the hips (eq. 3.1–3.3), feedback (eq. 3.4), targets (eq. 3.16).

    τ ż_i = −z_i − Σ_j w_ij q_j − β p_i + z_0 + v_i,   τ' ṗ_i = −p_i + q_i,   q_i = max(0, z_i)
    v_i = v_max · (2/π) atan(π a_i / 2),                θ̂_hip^l = −q_1 + q_2,  θ̂_hip^r = −q_3 + q_4

Neurons: 1 left extensor, 2 left flexor, 3 right extensor, 4 right flexor. Parameters of ch. 3.5.2. The text does
not give v_max; :attr:`CPGParams.v_max` = 1.0 is our choice (2.5 × z_0: a saturated feedback can silence or
drive a neuron; chosen from debugging runs that also varied other settings, not a clean comparison).

Initial state (interpretation). Ch. 3.5.2 prints z_1(0) = 0.05, z_2(0) = 0.05 (others 0). Read literally, both
neurons of the left hip start equal and the right pair starts at 0: each pair is then exactly symmetric, eq. 3.1–3.3
keep it symmetric, and with zero feedback the hip targets stay at 0 for ever. The robot then stands with its legs
together and topples like a stick (≈0.5 s from the posture of ch. 3.5.3), and the policy's white exploration noise,
low-passed by τ_CPG, is far too weak to start the rhythm before the fall: this is what an earlier study of 1400
trials saw (every trial fell ≈0.5 s in). It contradicts Fig. 3.6(1) and 3.7, where the robot *before learning*
takes a few steps and then falls, so the oscillator must run without feedback. We read the second index as a
misprint and start the left flexor and the right extensor, z_2(0) = z_3(0) = 0.05 (:data:`Z_INIT`): the targets
θ̂^l = −q_1 + q_2 > 0 and θ̂^r = −q_3 + q_4 < 0 then agree with the initial posture (left hip +5.5°, ahead; right
hip −5.5°, behind), and without feedback the robot takes 2–5 steps and falls, as in Fig. 3.6(1). The printed
state stays available as :data:`Z_INIT_PRINTED`.

:class:`CPG` integrates with explicit Euler in plain floats: the reference implementation. The walker runs the same
step compiled (:func:`synergy_cpg_biped.compiled.cpg_step`) on the same state array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Z_INIT = (0.0, 0.05, 0.05, 0.0)
"""Initial z (left flexor and right extensor excited; see the module docstring)."""
Z_INIT_PRINTED = (0.05, 0.05, 0.0, 0.0)
"""z_1(0) = z_2(0) = 0.05 as printed in ch. 3.5.2 (symmetric pairs: no rhythm without feedback)."""


@dataclass(frozen=True)
class CPGParams:
    """Oscillator parameters (ch. 3.5.2)."""

    tau: float = 0.041
    tau_prime: float = 0.36
    beta: float = 2.5
    z0: float = 0.4
    w_pair: float = 2.0
    """w_12 = w_21 = w_34 = w_43: extensor–flexor inhibition within a hip."""
    w_cross: float = 1.0
    """w_13 = w_31 = w_24 = w_42: inhibition between the same neurons of the two hips (anti-phase legs)."""
    v_max: float = 1.0
    """Feedback ceiling of eq. 3.4 (not printed in the dissertation)."""
    z_init: tuple[float, float, float, float] = Z_INIT
    p_init: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def weights(self) -> FloatArray:
        """W (4, 4), w_ij from neuron j to neuron i."""
        a, c = self.w_pair, self.w_cross
        return np.array([[0, a, c, 0], [a, 0, 0, c], [c, 0, 0, a], [0, c, a, 0]], dtype=float)

    def scaled(self, factor_tau: float = 1.0, factor_z0: float = 1.0) -> CPGParams:
        """The same oscillator with τ, τ' and z_0 scaled (the ±25 % study of ch. 3.5.3)."""
        return CPGParams(self.tau * factor_tau, self.tau_prime * factor_tau, self.beta, self.z0 * factor_z0,
                         self.w_pair, self.w_cross, self.v_max, self.z_init, self.p_init)


def feedback(a: ArrayLike, v_max: float) -> FloatArray:
    """v = v_max · (2/π) atan(π a / 2) (eq. 3.4)."""
    out: FloatArray = v_max * (2.0 / math.pi) * np.arctan(0.5 * math.pi * np.asarray(a, dtype=float))
    return out


def rhs(state: ArrayLike, v: ArrayLike, params: CPGParams) -> FloatArray:
    """d/dt [z (4), p (4)] for feedback v (4,) — the reference form of eq. 3.1–3.3 (vectorised numpy)."""
    s = np.asarray(state, dtype=float)
    z, p = s[:4], s[4:]
    q = np.maximum(0.0, z)
    dz = (-z - params.weights() @ q - params.beta * p + params.z0 + np.asarray(v, dtype=float)) / params.tau
    dp = (-p + q) / params.tau_prime
    return np.concatenate([dz, dp])


@dataclass
class CPG:
    """The four-neuron oscillator, Euler-integrated in plain floats (the reference for the compiled step)."""

    params: CPGParams = field(default_factory=CPGParams)

    def __post_init__(self) -> None:
        self.s: FloatArray = np.zeros(8)
        """[z_1..z_4, p_1..p_4], updated in place (the compiled control step holds on to this array)."""
        self.reset()

    def reset(self) -> None:
        self.s[:] = [*self.params.z_init, *self.params.p_init]

    def state(self) -> FloatArray:
        """[z_1..z_4, p_1..p_4] (a copy)."""
        return self.s.copy()

    def set_state(self, state: ArrayLike) -> None:
        self.s[:] = np.asarray(state, dtype=float)

    def coefficients(self) -> FloatArray:
        """[τ, τ', β, z_0, w_pair, w_cross] for :func:`synergy_cpg_biped.compiled.cpg_step`."""
        pr = self.params
        return np.array([pr.tau, pr.tau_prime, pr.beta, pr.z0, pr.w_pair, pr.w_cross])

    def step(self, v: list[float], dt: float) -> tuple[float, float]:
        """Advance by dt under feedback v (4 floats); returns the hip targets (θ̂_l, θ̂_r) of eq. 3.16."""
        pr = self.params
        z1, z2, z3, z4, p1, p2, p3, p4 = (float(x) for x in self.s)
        q1, q2, q3, q4 = max(z1, 0.0), max(z2, 0.0), max(z3, 0.0), max(z4, 0.0)
        a, c, b, z0 = pr.w_pair, pr.w_cross, pr.beta, pr.z0
        k, kp = dt / pr.tau, dt / pr.tau_prime
        z = [z1 + k * (-z1 - a * q2 - c * q3 - b * p1 + z0 + v[0]),
             z2 + k * (-z2 - a * q1 - c * q4 - b * p2 + z0 + v[1]),
             z3 + k * (-z3 - a * q4 - c * q1 - b * p3 + z0 + v[2]),
             z4 + k * (-z4 - a * q3 - c * q2 - b * p4 + z0 + v[3])]
        self.s[:] = [*z, p1 + kp * (q1 - p1), p2 + kp * (q2 - p2), p3 + kp * (q3 - p3), p4 + kp * (q4 - p4)]
        n1, n2, n3, n4 = (max(x, 0.0) for x in z)
        return n2 - n1, n4 - n3


def period_from_signal(t: FloatArray, y: FloatArray, skip: float = 2.0) -> float:
    """Mean period [s] between upward zero crossings of y(t) after ``skip`` seconds (linear interpolation)."""
    sel = t >= skip
    t, y = t[sel], y[sel] - np.mean(y[sel])
    idx = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    if idx.size < 3:
        return math.nan
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return float(np.mean(np.diff(tc)))


def free_run(params: CPGParams, duration: float = 10.0, dt: float = 0.001,
             z_init: tuple[float, float, float, float] = (0.05, 0.0, 0.0, 0.0)) -> tuple[FloatArray, FloatArray]:
    """The oscillator alone (v = 0) from ``z_init``: times and the two hip targets (T, 2)."""
    cpg = CPG(CPGParams(params.tau, params.tau_prime, params.beta, params.z0, params.w_pair, params.w_cross,
                        params.v_max, z_init, params.p_init))
    n = round(duration / dt)
    out = np.empty((n, 2))
    zero = [0.0, 0.0, 0.0, 0.0]
    for i in range(n):
        out[i] = cpg.step(zero, dt)
    times: FloatArray = dt * np.arange(1, n + 1, dtype=float)
    return times, out
