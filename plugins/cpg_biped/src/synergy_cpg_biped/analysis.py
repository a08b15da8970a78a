"""Gait analysis: the linearised return map (ch. 3.5.4) and robustness walks (ch. 3.6.3).

Return map. The dissertation samples the states of the robot and the CPG at a Poincaré section ("the right hip is
in its swinging phase and its angle is 0.2 rad"), from the 4th to the 6th step, with the initial speed drawn from
U(0.05, 0.15) m/s to perturb every dimension, fits a linear map to 1500 samples and checks that all its eigenvalues
lie inside the unit circle. Our version:

- the controller must be time-invariant for a fixed point to exist: the learned policy mean evaluated at every
  control step (the walker's policy rate "control"). Under policy rate "learn" the action is held for a learning
  step and that clock beats against the ≈0.5 s stride (strides of 0.496–0.506 s for one seed): the sampled-data
  loop has no exact periodic orbit, and the map fitted there (with the held action and hold time in the state)
  is a poor linear model. :class:`ReturnMap` says which kind it fitted (``autonomous``); :func:`lyapunov_spectrum`
  is the measure of local stability that needs no periodic orbit (its multipliers are the return map's
  eigenvalue moduli when there is one);
- the section is θ_hip^r crossing 0.2 rad upwards (hip joint angle, swinging forward); the section state is
  interpolated linearly between the two control steps (2 ms) around the crossing, so θ_hip^r is exactly 0.2 there;
- a section state (:meth:`Stepper.state`): robot z, pitch, hips, knees and all 7 velocities; CPG z_1..4, p_1..4;
  the knees' two filtered targets — 23 numbers, the walking distance excluded as in the text; the map is fitted on
  the 22 free coordinates (θ_hip^r is fixed on the section); the dissertation's map has 18 (it does not list them);
- the fixed point is the gait's section state after ``warm_strides`` = 30 strides from v0 = 0.1 m/s;
- perturbations are drawn directly in every dimension (Gaussian, ``scale`` × a per-dimension size) just after that
  crossing, the body height re-seated so the stance sole stays on the ground; each sample then runs two strides,
  and the pair of section states at the two crossings is one sample (x_n, x_{n+1}) of the map. Perturbing only v0
  (as printed) moves the samples along a one-parameter curve, which leaves a least-squares fit in 22 dimensions
  under-determined (:func:`printed_return_map` shows it); direct perturbation estimates the same Jacobian;
- A is fitted by least squares (with an intercept) on the deviations from the fixed point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from synergy_cpg_biped.features import hip_ngnet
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
    """The walker's state now (simulation, CPG, knee state machines), for :func:`restore`."""
    d = w.data
    return Snapshot(float(d.time), d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy(), d.ctrl.copy(),
                    w.cpg.state(), [int(p) for p in w.knees.phases], list(w.knees.filtered),
                    list(w.knees.contacts), w.steps)


def restore(w: Walker, s: Snapshot) -> None:
    """Put the walker back into the state of ``s``, so that the trial continues as it did from there."""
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


Policy = Callable[[FloatArray], FloatArray] | FloatArray
"""A controller to analyse: a map x → a evaluated at every learning step and held (any policy_rate), or the NGnet
mean weights W (K, 4), applied as the walker's policy rate says (every control step under "control", through
μ(x) = b(x)ᵀW held per learning step under "learn")."""


def install(w: Walker, policy: Policy) -> Callable[[FloatArray], FloatArray]:
    """Set ``policy`` up on the walker; returns the map x → a to hold per learning step (zeros when the walker
    applies the mean itself)."""
    if callable(policy):
        w.set_mean(None)
        return policy
    weights = np.ascontiguousarray(policy, dtype=np.float64)
    if w.params.policy_rate == "control":
        w.set_mean(weights)
        zero = np.zeros(4)
        return lambda x: zero
    w.set_mean(None)
    net = hip_ngnet()
    return lambda x: np.asarray(net(x) @ weights)


def _state23(w: Walker) -> FloatArray:
    """The 23 numbers of the closed loop's state (see :meth:`Stepper.state`)."""
    d = w.data
    return np.concatenate([d.qpos[1:7], d.qvel[:7], w.cpg.s, w.knees.filter_array])


def _set_state23(w: Walker, x: FloatArray) -> None:
    d = w.data
    d.qpos[1:7], d.qvel[:7] = x[:6], x[6:13]
    w.cpg.s[:] = x[13:21]
    w.knees.filter_array[:] = x[21:23]
    mujoco.mj_forward(w.model, d)


class Stepper:
    """The closed loop of :meth:`Walker.advance` one control step (2 ms) at a time.

    The action is re-evaluated every n_ctrl control steps and held, exactly as ``advance`` does (under policy rate
    "control" with mean weights the held action is zero and the walker adds the mean every control step). Resolving
    the Poincaré section inside a learning step needs the held action ``held`` and the control steps since the last
    update ``count`` as part of the state under policy rate "learn".
    """

    def __init__(self, w: Walker, policy: Policy) -> None:
        self.w = w
        self.act = install(w, policy)
        self.count = w.n_ctrl
        self.held = np.zeros(4)
        self.autonomous = w.params.policy_rate == "control" and w.mean_weights is not None
        """True when the controller is a time-invariant feedback law (no held action carries state)."""

    def step(self) -> bool:
        """One control step; False once the robot has fallen."""
        w = self.w
        d = w.data
        if self.count >= w.n_ctrl:
            self.held = np.asarray(self.act(w.observe()), dtype=np.float64).ravel().copy()
            self.count = 0
        w._offset[:] = self.held
        w.control_step()
        mujoco.mj_step(w.model, d, nstep=w.nstep)
        self.count += 1
        p = w.params
        return not (d.qpos[1] + w._hip0 < p.fall_height or abs(d.qpos[2]) > p.fall_pitch)

    def to_section(self, max_seconds: float = 5.0) -> FloatArray | None:
        """Step until θ_hip^r crosses SECTION_ANGLE upwards; the state there, interpolated linearly between the two
        control steps around the crossing (θ_hip^r = SECTION_ANGLE exactly). None on a fall or time-out."""
        d = self.w.data
        prev_state = self.state()
        prev = float(d.qpos[5])
        for _ in range(round(max_seconds / self.w.dt_ctrl)):
            if not self.step():
                return None
            cur = float(d.qpos[5])
            cur_state = self.state()
            if prev < SECTION_ANGLE <= cur:
                frac = (SECTION_ANGLE - prev) / (cur - prev)
                out: FloatArray = prev_state + frac * (cur_state - prev_state)
                if not self.autonomous:  # the hold clock and the held action are not interpolated
                    out[23:] = cur_state[23:]
                return out
            prev, prev_state = cur, cur_state
        return None

    def state(self) -> FloatArray:
        """z, pitch, hips, knees (6), 7 velocities, z_1..4, p_1..4, 2 filtered knee targets: (23,); under policy rate
        "learn" (or a held callable) also the held action (4) and the hold time: (28,)."""
        w = self.w
        base = _state23(w)
        if self.autonomous:
            return base
        return np.concatenate([base, self.held, [self.count * w.dt_ctrl]])


STATE_SCALE = np.concatenate([[0.0, 0.01, 0.01, 0.01, 0.01, 0.01], np.full(7, 0.05), np.full(8, 0.01),
                              [0.01, 0.01], np.full(4, 0.01), [0.0]])
"""Per-dimension perturbation size at ``scale`` = 1 (the first 23 entries for an autonomous controller). z is
re-seated (the stance sole stays on the ground); the hold time is perturbed by a whole number of control steps."""
SECTION_DIMS = np.array([i for i in range(23) if i != 4])
"""The section state's free coordinates: all but θ_hip^r (index 4), which is SECTION_ANGLE on the section."""


def _perturb(st: Stepper, rng: np.random.Generator, scale: float) -> None:
    w = st.w
    d, m = w.data, w.model
    soles = w.sole_ids
    mujoco.mj_kinematics(m, d)
    low0 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    dx = scale * STATE_SCALE * rng.standard_normal(STATE_SCALE.size)
    d.qpos[2:7] += dx[1:6]
    d.qvel[:7] += dx[6:13]
    w.cpg.s[:] += dx[13:21]
    w.knees.filter_array[:] += dx[21:23]
    if not st.autonomous:
        st.held = st.held + dx[23:27]
        st.count = int(np.clip(st.count + rng.integers(-2, 3), 0, w.n_ctrl))
    mujoco.mj_kinematics(m, d)
    low1 = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in soles)
    d.qpos[1] += low0 - low1
    mujoco.mj_forward(m, d)


@dataclass(frozen=True)
class ReturnMap:
    """Linearised return map x_{n+1} − x* ≈ A (x_n − x*) on the section (ch. 3.5.4)."""

    fixed_point: FloatArray
    """Section state x* (the last unperturbed crossing), see :meth:`Stepper.state`."""
    A: FloatArray
    """(n, n) least-squares Jacobian over the section's free coordinates (:data:`SECTION_DIMS`, plus the held
    action and hold time for a non-autonomous controller)."""
    eigenvalues: NDArray[np.complex128]
    samples: int
    residual_rms: float
    """RMS of the fit's residuals (in the units of the state)."""
    stride_drift: float
    """max |x_k − x_{k−1}| over the last unperturbed strides: how close the gait is to a fixed point."""
    autonomous: bool = True
    """Whether the controller is time-invariant (policy rate "control"); otherwise the map is of a sampled-data
    loop whose clock beats against the stride and has no exact fixed point."""

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))


def return_map(w: Walker, policy: Policy, samples: int = 300, scale: float = 0.2, warm_strides: int = 30,
               seed: int = 0, v0: float = 0.1) -> ReturnMap:
    """Fixed point after ``warm_strides`` strides from v0, then ``samples`` perturbed runs (see module doc).

    Each sample perturbs the state just after the last unperturbed crossing and runs two strides; the pair of
    (interpolated) section states (x_1, x_2) of the two crossings is one sample of the map, so both lie on the
    section and the fit is over its free coordinates.
    """
    rng = np.random.default_rng(seed)
    w.reset(v0=v0)
    st = Stepper(w, policy)
    states = []
    for k in range(warm_strides):
        x = st.to_section()
        if x is None:
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}; no fixed point to analyse")
        states.append(x)
    base, base_held, base_count = snapshot(w), st.held.copy(), st.count
    xs = np.asarray(states[-3:])
    fixed = states[-1]
    drift = float(np.max(np.abs(np.diff(xs, axis=0))))
    dims = SECTION_DIMS if st.autonomous else np.concatenate([SECTION_DIMS, np.arange(23, 28)])
    before, after = [], []
    for _ in range(samples):
        restore(w, base)
        st.held, st.count = base_held.copy(), base_count
        _perturb(st, rng, scale)
        x1 = st.to_section()
        x2 = st.to_section() if x1 is not None else None
        if x1 is None or x2 is None:
            continue
        before.append(x1[dims])
        after.append(x2[dims])
    if len(before) < dims.size + 2:
        raise RuntimeError(f"only {len(before)} of {samples} perturbed strides reached the next section")
    restore(w, base)
    b0 = np.asarray(before) - fixed[dims]
    a1 = np.asarray(after) - fixed[dims]
    design = np.hstack([b0, np.ones((b0.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(design, a1, rcond=None)
    A: FloatArray = np.asarray(coef[:-1].T, dtype=np.float64)
    resid = a1 - design @ coef
    eig: NDArray[np.complex128] = np.asarray(np.linalg.eigvals(A), dtype=np.complex128)
    return ReturnMap(fixed, A, eig, len(before), float(np.sqrt(np.mean(resid ** 2))), drift, st.autonomous)


@dataclass(frozen=True)
class LyapunovSpectrum:
    """Lyapunov exponents of the learned gait's closed loop, sampled at the learning steps, and the per-stride
    multipliers they imply (ch. 3.5.4 for a gait that is not an exact periodic orbit).

    For a periodic orbit the per-stride multipliers exp(λ_i T) *are* the moduli of its Floquet multipliers — the
    eigenvalues of the linearised return map. Under policy rate "learn" the loop sampled at the learning steps
    (:meth:`Stepper.state`'s 23 numbers) is a piecewise-smooth map with no time-shift symmetry (the policy clock),
    so there is no trivial multiplier: the gait is locally stable when every multiplier lies inside the unit
    circle (perturbations die out), and a multiplier above 1 means nearby walks separate (a chaotic gait), even if
    the walk itself stays bounded. (For an autonomous controller one exponent is the trivial 0 of the flow
    direction.)
    """

    exponents: FloatArray
    """(23,) [1/s], largest first."""
    stride_seconds: float
    """Mean stride period of the unperturbed gait (right-hip section to section)."""
    learning_steps: int
    eps: float

    @property
    def multipliers(self) -> FloatArray:
        """(23,) per-stride growth factors exp(λ_i T_stride), largest first."""
        out: FloatArray = np.exp(self.exponents * self.stride_seconds)
        return out


def lyapunov_exponents(step: Callable[[FloatArray, bool], FloatArray], x0: FloatArray, steps: int,
                       eps: float = 1e-6) -> FloatArray:
    """Lyapunov exponents per step of the map x → step(x) from x0 (Benettin et al. 1980), largest first.

    Each step applies the Jacobian to an orthonormal frame Q by forward differences (step(x + eps q_i) for every
    column), re-orthonormalises by QR and accumulates log |R_ii|. ``step(x, commit)`` is called with
    ``commit=False`` for the displaced copies and once with ``commit=True`` for the trajectory itself (last), so a
    stateful map can keep what it does not expose in x (here: MuJoCo's warm start, the knees' discrete phases).
    """
    x = np.asarray(x0, dtype=np.float64).copy()
    n = x.size
    Q = np.eye(n)
    logs = np.zeros(n)
    for _ in range(steps):
        cols = np.empty((n, n))
        for i in range(n):
            cols[:, i] = step(x + eps * Q[:, i], False)
        y = step(x, True)
        Q, R = np.linalg.qr((cols - y[:, None]) / eps)
        Q = Q * np.sign(np.diag(R))
        logs += np.log(np.abs(np.diag(R)))
        x = y
    out: FloatArray = np.sort(logs / steps)[::-1]
    return out


def lyapunov_spectrum(w: Walker, policy: Policy, learning_steps: int = 400, eps: float = 1e-6,
                      warm_strides: int = 30, v0: float = 0.1) -> LyapunovSpectrum:
    """:func:`lyapunov_exponents` of the learning-step map x_k → x_{k+1} of the noise-free closed loop (23-D state
    of :meth:`Stepper.state`, the walking distance left out), from the gait after ``warm_strides`` strides.

    Each displaced copy runs one learning step from the same MuJoCo state (warm start included); the knees'
    discrete phases and the foot switches are the trajectory's (a displacement of 1e-6 moves an event by a control
    step only when it sits within ≈1e-4 of a step boundary; results for eps = 1e-6 and 1e-5 agree to 1 %).
    """
    w.reset(v0=v0)
    st = Stepper(w, policy)
    crossings = []
    for k in range(warm_strides):
        if st.to_section() is None:
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}; no gait to analyse")
        crossings.append(w.time)
    while st.count < w.n_ctrl:  # run on to the next learning step
        st.step()
    base = [snapshot(w)]

    def one_step(x: FloatArray, commit: bool) -> FloatArray:
        restore(w, base[0])
        _set_state23(w, x)
        st.count = w.n_ctrl
        for _ in range(w.n_ctrl):
            if not st.step() and commit:
                raise RuntimeError("the gait fell during the analysis")
        if commit:
            base[0] = snapshot(w)
        return _state23(w)

    exps = lyapunov_exponents(one_step, _state23(w), learning_steps, eps) / w.dt
    stride = float(np.mean(np.diff(crossings[-10:]))) if len(crossings) > 2 else math.nan
    return LyapunovSpectrum(exps, stride, learning_steps, eps)


@dataclass(frozen=True)
class WalkResult:
    """How one :func:`walk` ended: whether it fell, its duration [s], the distance [m] and the touch-downs."""

    fell: bool
    seconds: float
    distance: float
    """[m] forward travel of the body."""
    steps: int
    """foot touch-downs."""

    @property
    def speed(self) -> float:
        return self.distance / self.seconds if self.seconds > 0 else math.nan


def walk(w: Walker, policy: Policy, seconds: float = 20.0, v0: float = 0.1) -> WalkResult:
    """One deterministic walk of up to ``seconds`` with ``policy`` (see :data:`Policy`)."""
    act = install(w, policy)
    x = w.reset(v0=v0)
    x0 = float(w.data.qpos[0])
    t_end = w.time + seconds
    while w.time < t_end and not w.fell:
        x, _, _ = w.advance(act(x))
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


def step_length_map(w: Walker, policy: Policy, walks: int = 30, seconds: float = 8.0, seed: int = 0,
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


def perturbation_decay(w: Walker, policy: Policy, samples: int = 50, strides: int = 10, scale: float = 1.0,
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
        if st.to_section() is None:
            raise RuntimeError(f"the gait fell before stride {k + 1} of {warm_strides}")
    base, base_held, base_count = snapshot(w), st.held.copy(), st.count
    ref = [st.state()]
    for _ in range(strides):
        st.to_section()
        ref.append(st.state())
    scale_vec = np.where(STATE_SCALE[:21] > 0, STATE_SCALE[:21], 1.0)
    ratios = []
    for _ in range(samples):
        restore(w, base)
        st.held, st.count = base_held.copy(), base_count
        _perturb(st, rng, scale)
        dev = [np.linalg.norm((st.state()[:21] - ref[0][:21]) / scale_vec)]
        ok = True
        for k in range(strides):
            if st.to_section() is None:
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


def printed_return_map(w: Walker, policy: Policy, walks: int = 300, seed: int = 0,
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
        if st.to_section() is None:
            continue
        x = st.to_section()
        y = st.to_section() if x is not None else None
        if x is None or y is None:
            continue
        xs.append(x)
        ys.append(y)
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
