"""Gait analysis: the linearised return map (ch. 3.5.4) and robustness walks (ch. 3.6.3).

Return map. The dissertation samples the states of the robot and the CPG at a Poincaré section ("the right hip is
in its swinging phase and its angle is 0.2 rad"), from the 4th to the 6th step, with the initial speed drawn from
U(0.05, 0.15) m/s to perturb every dimension, fits a linear map to 1500 samples and checks that all its eigenvalues
lie inside the unit circle. Our version:

- the section is θ_hip^r crossing 0.2 rad upwards (hip joint angle, swinging forward); the system is sampled at the
  learning steps (the policy's zero-order hold, 50 ms), so the section state is the first learning step after the
  crossing: a return map of the sampled closed loop. It is smooth where the crossing step does not change under
  the perturbations; the learned gaits lock onto a whole number of learning steps per stride (10 × 50 ms for seed
  0), and the fixed point is taken after ``warm_strides`` = 30 strides (the first strides still drift);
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


class Stepper:
    """The closed loop of :meth:`Walker.advance` one control step (2 ms) at a time, the policy held for n_ctrl steps.

    Walker.advance evaluates the policy once per learning step and holds its feedback; resolving the Poincaré
    section inside a learning step needs the held feedback ``v`` and the control steps since the last update
    ``count`` as part of the state. Stepping this way is numerically the same closed loop as ``advance``.
    """

    def __init__(self, w: Walker, policy: object) -> None:
        self.w, self.policy = w, policy
        self.count = w.n_ctrl
        self.v = [0.0, 0.0, 0.0, 0.0]

    def step(self) -> bool:
        """One control step; False once the robot has fallen."""
        w = self.w
        d = w.data
        if self.count >= w.n_ctrl:
            out = self.policy(w.observe())  # type: ignore[operator]
            a = np.asarray(out, dtype=np.float64).ravel()
            vmax = w.params.cpg.v_max
            self.v = [vmax * (2.0 / math.pi) * math.atan(0.5 * math.pi * float(x)) for x in a]
            self.count = 0
        th_l, th_r = w.cpg.step(self.v, w.dt_ctrl)
        kn_l, kn_r = w.knees.update(d.qpos[3], d.qpos[5], d.sensordata[0] > 0.0, d.sensordata[1] > 0.0, w.dt_ctrl)
        d.ctrl[0], d.ctrl[1], d.ctrl[2], d.ctrl[3] = th_l, kn_l, th_r, kn_r
        mujoco.mj_step(w.model, d, nstep=w.nstep)
        self.count += 1
        p = w.params
        return not (d.qpos[1] + w._hip0 < p.fall_height or abs(d.qpos[2]) > p.fall_pitch)

    def to_section(self, max_seconds: float = 5.0) -> bool:
        """Step until θ_hip^r crosses SECTION_ANGLE upwards; False on a fall or time-out."""
        d = self.w.data
        prev = float(d.qpos[5])
        for _ in range(round(max_seconds / self.w.dt_ctrl)):
            if not self.step():
                return False
            cur = float(d.qpos[5])
            if prev < SECTION_ANGLE <= cur:
                return True
            prev = cur
        return False

    def state(self) -> FloatArray:
        """(28,) z, pitch, hips, knees, 7 velocities, z_1..4, p_1..4, 2 filtered knee targets, held v (4), hold time."""
        w, d = self.w, self.w.data
        return np.concatenate([d.qpos[1:7], d.qvel[:7], w.cpg.state(), np.asarray(w.knees.filtered),
                               np.asarray(self.v), [self.count * w.dt_ctrl]])


STATE_SCALE = np.concatenate([[0.0, 0.01, 0.01, 0.01, 0.01, 0.01], np.full(7, 0.05), np.full(8, 0.01),
                              [0.01, 0.01], np.full(4, 0.01), [0.0]])
"""Per-dimension perturbation size at ``scale`` = 1. z is re-seated (the stance sole stays on the ground); the hold
time is perturbed by a whole number of control steps (see :func:`_perturb`)."""


def _perturb(st: Stepper, rng: np.random.Generator, scale: float) -> None:
    w = st.w
    d, m = w.data, w.model
    soles = w.sole_ids
    mujoco.mj_kinematics(m, d)
    low0 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    dx = scale * STATE_SCALE * rng.standard_normal(STATE_SCALE.size)
    d.qpos[2:7] += dx[1:6]
    d.qvel[:7] += dx[6:13]
    w.cpg.set_state(w.cpg.state() + dx[13:21])
    w.knees.filtered = [w.knees.filtered[0] + dx[21], w.knees.filtered[1] + dx[22]]
    st.v = [v + e for v, e in zip(st.v, dx[23:27], strict=True)]
    st.count = int(np.clip(st.count + rng.integers(-2, 3), 0, w.n_ctrl))
    mujoco.mj_kinematics(m, d)
    low1 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    d.qpos[1] += low0 - low1
    mujoco.mj_forward(m, d)


@dataclass(frozen=True)
class ReturnMap:
    """Linearised return map x_{n+1} − x* ≈ A (x_n − x*) at the section (ch. 3.5.4)."""

    fixed_point: FloatArray
    """(28,) section state x* (mean of the last strides of the unperturbed gait), see :meth:`Stepper.state`."""
    A: FloatArray
    """(28, 28) least-squares Jacobian."""
    eigenvalues: NDArray[np.complex128]
    """(28,) complex eigenvalues of A."""
    samples: int
    residual_rms: float
    """RMS of the fit's residuals (in the units of the state)."""
    stride_drift: float
    """max |x_k − x_{k−1}| over the last unperturbed strides: how close the gait is to a fixed point."""

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))


def return_map(w: Walker, policy: object, samples: int = 300, scale: float = 1.0, warm_strides: int = 30,
               seed: int = 0, v0: float = 0.1) -> ReturnMap:
    """Fixed point after ``warm_strides`` strides from v0, then ``samples`` perturbed strides (see module doc)."""
    rng = np.random.default_rng(seed)
    w.reset(v0=v0)
    st = Stepper(w, policy)
    states = []
    for k in range(warm_strides):
        if not st.to_section():
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}; no fixed point to analyse")
        states.append(st.state())
    base, base_v, base_count = snapshot(w), list(st.v), st.count
    xs = np.asarray(states[-3:])
    fixed = xs.mean(axis=0)
    drift = float(np.max(np.abs(np.diff(xs, axis=0))))
    before, after = [], []
    for _ in range(samples):
        restore(w, base)
        st.v, st.count = list(base_v), base_count
        _perturb(st, rng, scale)
        x0 = st.state()
        if not st.to_section():
            continue
        before.append(x0)
        after.append(st.state())
    if len(before) < STATE_SCALE.size + 2:
        raise RuntimeError(f"only {len(before)} of {samples} perturbed strides reached the next section")
    restore(w, base)
    b0 = np.asarray(before) - states[-1]
    a1 = np.asarray(after) - states[-1]
    design = np.hstack([b0, np.ones((b0.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(design, a1, rcond=None)
    A: FloatArray = np.asarray(coef[:-1].T, dtype=np.float64)
    resid = a1 - design @ coef
    eig: NDArray[np.complex128] = np.asarray(np.linalg.eigvals(A), dtype=np.complex128)
    return ReturnMap(fixed, A, eig, len(before), float(np.sqrt(np.mean(resid ** 2))), drift)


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


@dataclass(frozen=True)
class StepLengthMap:
    """1-D return map of the step length d at right touch-down, d_{n+1} ≈ slope · d_n + c (as Fig. 3.12)."""

    slope: float
    intercept: float
    fixed_point: float
    """[m] d* = c / (1 − slope)."""
    pairs: int
    walks: int
    residual_rms: float


def step_length_map(w: Walker, policy: object, walks: int = 30, seconds: float = 8.0, seed: int = 0,
                    v0_range: tuple[float, float] = (0.05, 0.15), skip: int = 1) -> StepLengthMap:
    """Walks from v0 ~ U(v0_range) (ch. 3.5.4); pairs (d_n, d_{n+1}) of successive right touch-downs, after ``skip``.

    d is the distance between the right and the left sole when the right foot's switch closes (ch. 3.6.2).
    """
    rng = np.random.default_rng(seed)
    xs: list[float] = []
    ys: list[float] = []
    for _ in range(walks):
        res = walk(w, policy, seconds, float(rng.uniform(*v0_range)))
        if res.fell:
            continue
        d = [length for _, leg, length in w.touchdown_log if leg == 1][skip:]
        xs += d[:-1]
        ys += d[1:]
    if len(xs) < 3:
        raise RuntimeError(f"only {len(xs)} step pairs from {walks} walks; the gait falls")
    x, y = np.asarray(xs), np.asarray(ys)
    design = np.stack([x, np.ones_like(x)], axis=1)
    (slope, c), *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ np.array([slope, c])
    return StepLengthMap(float(slope), float(c), float(c / (1.0 - slope)), x.size, walks,
                         float(np.sqrt(np.mean(resid ** 2))))


def perturbation_decay(w: Walker, policy: object, samples: int = 50, strides: int = 10, scale: float = 1.0,
                       warm_strides: int = 30, seed: int = 0, v0: float = 0.1) -> FloatArray:
    """Median ratio |x_k − x_k^ref| / |x_0 − x_0^ref| after k = 1..strides strides of a perturbed gait.

    A direct test of local stability that does not need a fixed point of the sampled-data loop: the reference is
    the unperturbed continuation from the same section state. Deviations are measured on the robot and CPG part of
    the section state (the first 21 entries, without the held feedback and the hold time), each dimension divided
    by its perturbation size.
    """
    rng = np.random.default_rng(seed)
    w.reset(v0=v0)
    st = Stepper(w, policy)
    for k in range(warm_strides):
        if not st.to_section():
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}")
    base, base_v, base_count = snapshot(w), list(st.v), st.count
    ref = [st.state()]
    for _ in range(strides):
        st.to_section()
        ref.append(st.state())
    scale_vec = np.where(STATE_SCALE[:21] > 0, STATE_SCALE[:21], 1.0)
    ratios = []
    for _ in range(samples):
        restore(w, base)
        st.v, st.count = list(base_v), base_count
        _perturb(st, rng, scale)
        dev = [np.linalg.norm((st.state()[:21] - ref[0][:21]) / scale_vec)]
        ok = True
        for k in range(strides):
            if not st.to_section():
                ok = False
                break
            dev.append(np.linalg.norm((st.state()[:21] - ref[k + 1][:21]) / scale_vec))
        if ok:
            ratios.append(np.asarray(dev[1:]) / dev[0])
    restore(w, base)
    if not ratios:
        raise RuntimeError("every perturbed gait fell")
    out: FloatArray = np.median(np.asarray(ratios), axis=0)
    return out


@dataclass(frozen=True)
class PrintedReturnMap:
    """The map fitted as printed in ch. 3.5.4: section states of the 4th → 6th step of walks from random v0."""

    eigenvalues: NDArray[np.complex128]
    samples: int
    effective_rank: int
    """Directions the v0 perturbation excites: singular values of the centred inputs above 1e-3 × the largest."""
    residual_rms: float

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))


def printed_return_map(w: Walker, policy: object, walks: int = 300, seed: int = 0,
                       v0_range: tuple[float, float] = (0.05, 0.15)) -> PrintedReturnMap:
    """Walks from v0 ~ U(v0_range); x_n at the 2nd right-hip section (the 4th step), x_{n+1} at the 3rd (6th step).

    The least-squares fit (minimum norm) of x_{n+1} − x̄' = A (x_n − x̄) as the text describes it. A single
    random v0 excites only a few directions of the 28-D section state (see ``effective_rank``); the fit leaves the
    rest of A at zero, so its spectrum says little about them. Reported beside :func:`return_map` for comparison.
    """
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for _ in range(walks):
        w.reset(v0=float(rng.uniform(*v0_range)))
        st = Stepper(w, policy)
        if not (st.to_section() and st.to_section()):
            continue
        x = st.state()
        if not st.to_section():
            continue
        xs.append(x)
        ys.append(st.state())
    if len(xs) < 3:
        raise RuntimeError(f"only {len(xs)} of {walks} walks reached the 6th step")
    x0 = np.asarray(xs) - np.mean(xs, axis=0)
    y0 = np.asarray(ys) - np.mean(ys, axis=0)
    coef, *_ = np.linalg.lstsq(x0, y0, rcond=1e-3)
    A: FloatArray = np.asarray(coef.T, dtype=np.float64)
    sv = np.linalg.svd(x0, compute_uv=False)
    rank = int(np.sum(sv > 1e-3 * sv[0])) if sv[0] > 0 else 0
    resid = y0 - x0 @ coef
    eig: NDArray[np.complex128] = np.asarray(np.linalg.eigvals(A), dtype=np.complex128)
    return PrintedReturnMap(eig, len(xs), rank, float(np.sqrt(np.mean(resid ** 2))))
