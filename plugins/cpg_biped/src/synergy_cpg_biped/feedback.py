"""A compact sensory feedback for the CPG: a = K x + b, mirror-symmetric in the legs, evaluated every control step.

Same inputs and same feedback structure as the NGnet policy (eq. 3.4: v = v_max (2/π) atan(π a / 2) into the four
neurons), but a = μ(x) is linear in the hip state x = (θ^l + θ_p, θ̇^l + θ̇_p, θ^r + θ_p, θ̇^r + θ̇_p), scaled by
:data:`X_SCALE`, and shares its parameters between the legs: swapping the legs swaps x's halves and the neuron
pairs (1 ↔ 3, 2 ↔ 4), so 10 numbers θ describe it (:func:`gains`):

    a_1 = θ_0 x̂_own,angle + θ_1 x̂_own,rate + θ_2 x̂_other,angle + θ_3 x̂_other,rate + θ_4    (extensor)
    a_2 = θ_5 …                                                              … + θ_9    (flexor)

and the right leg's a_3, a_4 are the same rows with own/other exchanged. θ = 0 is the oscillator without feedback.
:class:`FeedbackWalker` evaluates a at every control step (compiled, :func:`linear_feedback`), so the noise-free
closed loop is a time-invariant feedback law — a gait can be a periodic orbit with a proper return map.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from synergy_cpg_biped.walker import Walker, WalkerParams

FloatArray = NDArray[np.float64]
N_PARAMS = 10
X_SCALE = (0.3, 3.0, 0.3, 3.0)
"""[rad, rad/s] x is divided by these (about the walking gait's amplitudes) so the gains are of order 1."""


def gains(theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """θ (10,) → (K (4, 4) on the scaled x, b (4,)), mirror-symmetric in the legs (module docstring)."""
    t = np.asarray(theta, dtype=np.float64).ravel()
    if t.size != N_PARAMS:
        raise ValueError(f"feedback parameters: expected {N_PARAMS} numbers, got {t.size}")
    ext, flex = t[0:4], t[5:9]
    K = np.array([ext, flex, [*ext[2:], *ext[:2]], [*flex[2:], *flex[:2]]], dtype=np.float64)
    b = np.array([t[4], t[9], t[4], t[9]], dtype=np.float64)
    return K, b


@njit(cache=True)
def linear_feedback(qpos: FloatArray, qvel: FloatArray, K: FloatArray, b: FloatArray, inv_scale: FloatArray,
                    out: FloatArray) -> None:  # pragma: no cover - compiled
    """out = K x̂ + b at the walker's current state (x̂ = x / X_SCALE)."""
    x0 = (qpos[3] + qpos[2]) * inv_scale[0]
    x1 = (qvel[3] + qvel[2]) * inv_scale[1]
    x2 = (qpos[5] + qpos[2]) * inv_scale[2]
    x3 = (qvel[5] + qvel[2]) * inv_scale[3]
    for i in range(4):
        out[i] = b[i] + K[i, 0] * x0 + K[i, 1] * x1 + K[i, 2] * x2 + K[i, 3] * x3


def feedback_of(theta: ArrayLike, x: ArrayLike) -> FloatArray:
    """a = K x̂ + b for an observation x (4,) (the reference form of what :class:`FeedbackWalker` applies)."""
    K, b = gains(theta)
    out: FloatArray = K @ (np.asarray(x, dtype=np.float64) / np.asarray(X_SCALE)) + b
    return out


class FeedbackWalker(Walker):
    """The walker whose action is the compact feedback of :meth:`set_feedback`, evaluated every control step.

    The action passed to :meth:`Walker.advance` is ignored (overwritten each control step); pass zeros."""

    def __init__(self, params: WalkerParams | None = None, model: mujoco.MjModel | None = None) -> None:
        super().__init__(params, model)
        self._K, self._b = gains(np.zeros(N_PARAMS))
        self._inv_scale = 1.0 / np.asarray(X_SCALE, dtype=np.float64)
        self.theta: FloatArray = np.zeros(N_PARAMS)

    def set_feedback(self, theta: ArrayLike) -> None:
        """Use the feedback parameters θ (10,) from the next control step on."""
        self.theta = np.asarray(theta, dtype=np.float64).ravel().copy()
        K, b = gains(self.theta)
        self._K[:], self._b[:] = K, b

    def control_step(self) -> None:
        """a = K x̂ + b at this control step, then the compiled CPG + knee step (the NGnet mean is not set)."""
        args = self._args
        linear_feedback(args[0], args[1], self._K, self._b, self._inv_scale, self._offset)
        super().control_step()
