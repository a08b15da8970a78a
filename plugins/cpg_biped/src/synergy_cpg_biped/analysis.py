"""Gait analysis: the linearised return map (ch. 3.5.4) and robustness walks (ch. 3.6.3).

Return map. The dissertation samples the states of the robot and the CPG at a Poincaré section ("the right hip is
in its swinging phase and its angle is 0.2 rad"), from the 4th to the 6th step, with the initial speed drawn from
U(0.05, 0.15) m/s to perturb every dimension, fits a linear map to 1500 samples and checks that all its eigenvalues
lie inside the unit circle. Our version:

- the section is θ_hip^r crossing 0.2 rad upwards (hip joint angle, swinging forward); the system is sampled at the
  learning steps (the policy's zero-order hold), so the section state is the first learning step after the
  crossing: a map of the sampled closed loop;
- a section state is the vector :func:`section_state` (robot: z, pitch, hips, knees and all 7 velocities; CPG:
  z_1..4, p_1..4; the knees' two filtered targets) — 23 numbers, the walking distance excluded as in the text;
- perturbations are drawn directly at the fixed point in every dimension (Gaussian, ``scale`` × a per-dimension
  size), the body height re-seated so the stance sole stays on the ground; then one stride is simulated to the next
  crossing. Perturbing only v0 (as printed) moves the samples along a one-parameter curve, which leaves a
  least-squares fit in 23 dimensions under-determined; direct perturbation is the standard estimate of the same
  Jacobian;
- A is fitted by least squares (with an intercept) on the deviations from the fixed point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from synergy_cpg_biped.walker import Walker

FloatArray = NDArray[np.float64]
SECTION_ANGLE = 0.2
"""[rad] θ_hip^r at the Poincaré section (ch. 3.5.4)."""


@dataclass
class Snapshot:
    """Everything :class:`Walker` needs to resume a trial exactly."""

    time: float
    qpos: FloatArray
    qvel: FloatArray
    qacc_warmstart: FloatArray
    ctrl: FloatArray
    cpg: FloatArray
    phases: list[int]
    filtered: list[float]
    contacts: list[bool]
    steps: int = 0
    extra: dict[str, float] = field(default_factory=dict)


def snapshot(w: Walker) -> Snapshot:
    d = w.data
    return Snapshot(float(d.time), d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy(), d.ctrl.copy(),
                    w.cpg.state(), [int(p) for p in w.knees.phases], list(w.knees.filtered),
                    list(w.knees.contacts), w.steps)


def restore(w: Walker, s: Snapshot) -> None:
    from synergy_cpg_biped.knee import Phase

    m, d = w.model, w.data
    mujoco.mj_resetData(m, d)
    d.time = s.time
    d.qpos[:], d.qvel[:], d.qacc_warmstart[:], d.ctrl[:] = s.qpos, s.qvel, s.qacc_warmstart, s.ctrl
    mujoco.mj_forward(m, d)
    w.cpg.set_state(s.cpg)
    w.knees.phases = [Phase(p) for p in s.phases]
    w.knees.filtered = list(s.filtered)
    w.knees.contacts = list(s.contacts)
    w.steps, w.fell = s.steps, False
    w._penalty_left = 0


def section_state(w: Walker) -> FloatArray:
    """(23,) [z, pitch, hip_l, knee_l, hip_r, knee_r, 7 velocities, z_1..4, p_1..4, 2 filtered knee targets]."""
    d = w.data
    return np.concatenate([d.qpos[1:], d.qvel, w.cpg.state(), np.asarray(w.knees.filtered)])


STATE_SCALE = np.concatenate([[0.0, 0.01, 0.01, 0.01, 0.01, 0.01], np.full(7, 0.05), np.full(8, 0.01),
                              [0.01, 0.01]])
"""Per-dimension perturbation size at ``scale`` = 1 (z is re-seated, so its own entry is 0)."""


def run_to_section(w: Walker, policy: object, max_seconds: float = 5.0) -> bool:
    """Advance with the deterministic ``policy(x)`` until θ_hip^r crosses SECTION_ANGLE upwards; False on a fall."""
    x = w.observe()
    prev = float(w.data.qpos[5])
    t_end = w.time + max_seconds
    while w.time < t_end:
        x, _, _ = w.advance(policy(x))  # type: ignore[operator]
        if w.fell:
            return False
        cur = float(w.data.qpos[5])
        if prev < SECTION_ANGLE <= cur:
            return True
        prev = cur
    return False


def _perturb(w: Walker, rng: np.random.Generator, scale: float) -> None:
    d, m = w.data, w.model
    soles = w.sole_ids
    mujoco.mj_kinematics(m, d)
    low0 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    dx = scale * STATE_SCALE * rng.standard_normal(STATE_SCALE.size)
    d.qpos[2:] += dx[1:6]
    d.qvel[:] += dx[6:13]
    w.cpg.set_state(w.cpg.state() + dx[13:21])
    w.knees.filtered = [w.knees.filtered[0] + dx[21], w.knees.filtered[1] + dx[22]]
    mujoco.mj_kinematics(m, d)
    low1 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    d.qpos[1] += low0 - low1
    mujoco.mj_forward(m, d)


@dataclass(frozen=True)
class ReturnMap:
    """Linearised return map x_{n+1} − x* ≈ A (x_n − x*) at the section (ch. 3.5.4)."""

    fixed_point: FloatArray
    """(23,) section state x* (mean of the last strides of the unperturbed gait)."""
    A: FloatArray
    """(23, 23) least-squares Jacobian."""
    eigenvalues: FloatArray
    """(23,) complex eigenvalues of A."""
    samples: int
    residual_rms: float
    """RMS of the fit's residuals (in the units of the state)."""
    stride_drift: float
    """max |x_k − x_{k−1}| over the last unperturbed strides: how close the gait is to a fixed point."""

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))


def return_map(w: Walker, policy: object, samples: int = 300, scale: float = 1.0, warm_strides: int = 8,
               seed: int = 0, v0: float = 0.1) -> ReturnMap:
    """Fixed point after ``warm_strides`` strides from v0, then ``samples`` perturbed strides (see module doc)."""
    rng = np.random.default_rng(seed)
    w.reset(v0=v0)
    states = []
    for k in range(warm_strides):
        if not run_to_section(w, policy):
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}; no fixed point to analyse")
        states.append(section_state(w))
    base = snapshot(w)
    xs = np.asarray(states[-3:])
    fixed = xs.mean(axis=0)
    drift = float(np.max(np.abs(np.diff(xs, axis=0))))
    before, after = [], []
    for _ in range(samples):
        restore(w, base)
        _perturb(w, rng, scale)
        x0 = section_state(w)
        if not run_to_section(w, policy):
            continue
        before.append(x0)
        after.append(section_state(w))
    if len(before) < STATE_SCALE.size + 2:
        raise RuntimeError(f"only {len(before)} of {samples} perturbed strides reached the next section")
    b0 = np.asarray(before) - base_state(base, w)
    a1 = np.asarray(after) - fixed
    design = np.hstack([b0, np.ones((b0.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(design, a1, rcond=None)
    A = coef[:-1].T
    resid = a1 - design @ coef
    return ReturnMap(fixed, A, np.linalg.eigvals(A), len(before), float(np.sqrt(np.mean(resid ** 2))), drift)


def base_state(s: Snapshot, w: Walker) -> FloatArray:
    restore(w, s)
    return section_state(w)


@dataclass(frozen=True)
class WalkResult:
    fell: bool
    seconds: float
    distance: float
    """[m] forward travel of the body."""
    steps: int
    """foot touch-downs."""

    @property
    def speed(self) -> float:
        return self.distance / self.seconds if self.seconds > 0 else math.nan


def walk(w: Walker, policy: object, seconds: float = 20.0, v0: float = 0.1) -> WalkResult:
    """One deterministic walk of up to ``seconds`` with ``policy(x)``."""
    x = w.reset(v0=v0)
    x0 = float(w.data.qpos[0])
    t_end = w.time + seconds
    while w.time < t_end and not w.fell:
        x, _, _ = w.advance(policy(x))  # type: ignore[operator]
    return WalkResult(w.fell, w.time, float(w.data.qpos[0]) - x0, len(w.touchdown_log))
