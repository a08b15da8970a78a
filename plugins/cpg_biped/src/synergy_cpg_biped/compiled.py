"""The controller's inner loop compiled with numba: one control step of policy mean + CPG + knee state machine.

Per control step (2 ms) the walker runs, in Python, one call of :func:`control_step` and one ``mj_step``; everything
between the sensors and the servo targets happens in this compiled function, on the walker's state arrays in place:

1. optionally the policy mean μ(x) = Wᵀ b(x) of the NGnet (eq. 3.19–3.21) at the current state x (``use_mean``),
   plus the held offset (the exploration noise σ n of eq. 3.6, or the whole action when the mean is not used);
2. the feedback v = v_max g(a) (eq. 3.4) and one explicit Euler step of the Matsuoka oscillator (eq. 3.1–3.3),
   giving the hip targets of eq. 3.16;
3. the knee state machine (Fig. 3.4) with its foot-switch edges and the 0.03 s low-pass on its targets.

The reference implementations are :class:`synergy_cpg_biped.cpg.CPG`, :class:`synergy_cpg_biped.knee.
KneeStateMachine` and :class:`pipeline.learning.NGnet`; ``tests/test_compiled.py`` checks this module against
them (the CPG and the knees bit for bit, the NGnet mean within the truncation bound below). The NGnet product skips
bases whose weight is below :data:`TRUNCATION` (the normalised factors are evaluated in full), so the mean differs
from the dense one by at most K · TRUNCATION · max|W| (< 1e-6 · max|W| for K = 9216).
Functions are compiled on first use and cached on disk (``cache=True``): the first call in a fresh environment
costs a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
TRUNCATION = 1e-10
"""Bases with b_k(x) below this are left out of the per-control-step NGnet mean (see the module docstring)."""

LIFT, SWING, STANCE, PUSH = 0, 1, 2, 3


@njit(cache=True)
def ngnet_factors(x: FloatArray, centers: FloatArray, inv_sigma: FloatArray, starts: NDArray[np.int64],
                  counts: NDArray[np.int64], out: FloatArray) -> None:  # pragma: no cover - compiled
    """The normalised one-dimensional factors of the NGnet at x, concatenated, into ``out`` (as NGnet.factors)."""
    for d in range(x.shape[0]):
        s, n = starts[d], counts[d]
        qmin = math.inf
        for j in range(n):
            z = (x[d] - centers[s + j]) * inv_sigma[d]
            q = z * z
            out[s + j] = q
            if q < qmin:
                qmin = q
        tot = 0.0
        for j in range(n):
            g = math.exp(-(out[s + j] - qmin))
            out[s + j] = g
            tot += g
        for j in range(n):
            out[s + j] /= tot


@njit(cache=True)
def ngnet_mean(f: FloatArray, starts: NDArray[np.int64], counts: NDArray[np.int64], W: FloatArray,
               mu: FloatArray, bsum: FloatArray, accumulate: bool) -> None:  # pragma: no cover - compiled
    """μ = Wᵀ b for the 4-D separable NGnet with factors f; with ``accumulate``, bsum += b (same truncation)."""
    n1, n2, n3, n4 = counts[0], counts[1], counts[2], counts[3]
    s1, s2, s3, s4 = starts[0], starts[1], starts[2], starts[3]
    m = mu.shape[0]
    for c in range(m):
        mu[c] = 0.0
    for i in range(n1):
        a = f[s1 + i]
        if a < TRUNCATION:
            continue
        for j in range(n2):
            ab = a * f[s2 + j]
            if ab < TRUNCATION:
                continue
            for k in range(n3):
                abc = ab * f[s3 + k]
                if abc < TRUNCATION:
                    continue
                base = ((i * n2 + j) * n3 + k) * n4
                for l_ in range(n4):
                    w = abc * f[s4 + l_]
                    if w < TRUNCATION:
                        continue
                    idx = base + l_
                    if accumulate:
                        bsum[idx] += w
                    for c in range(m):
                        mu[c] += w * W[idx, c]


@njit(cache=True)
def cpg_step(s: FloatArray, v0: float, v1: float, v2: float, v3: float, p: FloatArray,
             dt: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """One Euler step of eq. 3.1–3.3 on s = [z (4), p (4)] in place (as CPG.step); returns the hip targets.

    p = [τ, τ', β, z_0, w_pair, w_cross].
    """
    z1, z2, z3, z4, p1, p2, p3, p4 = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
    q1, q2, q3, q4 = max(z1, 0.0), max(z2, 0.0), max(z3, 0.0), max(z4, 0.0)
    a, c, b, z0 = p[4], p[5], p[2], p[3]
    k, kp = dt / p[0], dt / p[1]
    s[0] = z1 + k * (-z1 - a * q2 - c * q3 - b * p1 + z0 + v0)
    s[1] = z2 + k * (-z2 - a * q1 - c * q4 - b * p2 + z0 + v1)
    s[2] = z3 + k * (-z3 - a * q4 - c * q1 - b * p3 + z0 + v2)
    s[3] = z4 + k * (-z4 - a * q3 - c * q2 - b * p4 + z0 + v3)
    s[4] = p1 + kp * (q1 - p1)
    s[5] = p2 + kp * (q2 - p2)
    s[6] = p3 + kp * (q3 - p3)
    s[7] = p4 + kp * (q4 - p4)
    return max(s[1], 0.0) - max(s[0], 0.0), max(s[3], 0.0) - max(s[2], 0.0)


@njit(cache=True)
def knee_update(phases: NDArray[np.int64], filt: FloatArray, contacts: NDArray[np.int64],
                touchdowns: NDArray[np.int64], hip_l: float, hip_r: float, c_l: bool, c_r: bool,
                kp: FloatArray, dt: float) -> None:  # pragma: no cover - compiled
    """The transitions of Fig. 3.4 and the target low-pass, in place (as KneeStateMachine.update).

    kp = [θ_1, θ_2, θ_3, θ_4, b, filter τ].
    """
    down0 = c_l and contacts[0] == 0
    down1 = c_r and contacts[1] == 0
    contacts[0] = 1 if c_l else 0
    contacts[1] = 1 if c_r else 0
    for s in range(2):
        hs = hip_l if s == 0 else hip_r
        ho = hip_r if s == 0 else hip_l
        delta = hs - ho
        down_s = down0 if s == 0 else down1
        down_o = down1 if s == 0 else down0
        ph = phases[s]
        if ph == LIFT:
            if down_s:
                phases[s] = STANCE
                touchdowns[s] += 1
            elif delta > -kp[4]:
                phases[s] = SWING
        elif ph == SWING:
            if down_s:
                phases[s] = STANCE
                touchdowns[s] += 1
        elif ph == STANCE:
            if delta < kp[4]:
                phases[s] = PUSH
        elif down_o and delta < 0.0:
            phases[s] = LIFT
    k = dt / (kp[5] + dt)
    filt[0] += k * (kp[phases[0]] - filt[0])
    filt[1] += k * (kp[phases[1]] - filt[1])


@njit(cache=True)
def control_step(qpos: FloatArray, qvel: FloatArray, sens: FloatArray, ctrl: FloatArray, offset: FloatArray,
                 flags: NDArray[np.int64], W: FloatArray, f: FloatArray, centers: FloatArray, inv_sigma: FloatArray,
                 starts: NDArray[np.int64], counts: NDArray[np.int64], bsum: FloatArray, mu: FloatArray,
                 v_max: float, cpg: FloatArray, cpg_p: FloatArray, phases: NDArray[np.int64], filt: FloatArray,
                 contacts: NDArray[np.int64], touchdowns: NDArray[np.int64], knee_p: FloatArray,
                 dt: float) -> None:  # pragma: no cover - compiled
    """Sensors → servo targets for one control step (module docstring), writing ``ctrl`` [hip_l, knee_l, hip_r,
    knee_r]. The MuJoCo state layout is the biped's: qpos = [x, z, pitch, hip_l, knee_l, hip_r, knee_r].
    ``flags`` = [use the mean, accumulate the features] (an array, so the caller can pass one fixed argument tuple:
    the call then costs ≈2 µs)."""
    use_mean = flags[0] != 0
    accumulate = flags[1] != 0
    a0, a1, a2, a3 = offset[0], offset[1], offset[2], offset[3]
    if use_mean:
        x = np.empty(4)
        x[0] = qpos[3] + qpos[2]
        x[1] = qvel[3] + qvel[2]
        x[2] = qpos[5] + qpos[2]
        x[3] = qvel[5] + qvel[2]
        ngnet_factors(x, centers, inv_sigma, starts, counts, f)
        ngnet_mean(f, starts, counts, W, mu, bsum, accumulate)
        a0 += mu[0]
        a1 += mu[1]
        a2 += mu[2]
        a3 += mu[3]
    g = v_max * (2.0 / math.pi)
    h = 0.5 * math.pi
    th_l, th_r = cpg_step(cpg, g * math.atan(h * a0), g * math.atan(h * a1), g * math.atan(h * a2),
                          g * math.atan(h * a3), cpg_p, dt)
    knee_update(phases, filt, contacts, touchdowns, qpos[3], qpos[5], sens[0] > 0.0, sens[1] > 0.0, knee_p, dt)
    ctrl[0] = th_l
    ctrl[1] = filt[0]
    ctrl[2] = th_r
    ctrl[3] = filt[1]
