"""One walking trial: CPG hips + knee state machine on the MuJoCo biped, reward and falls (ch. 3.4–3.5).

Time scales: physics 1 ms (MJCF); the CPG, the state machine and the servo targets update every ``control_dt``
(2 ms, MuJoCo runs the PD servos of eq. 3.17–3.18 inside ``mj_step`` with ``nstep``); learning steps every
``learn_dt`` (20 ms). How the policy acts between learning steps is ``policy_rate``:

- ``"learn"`` (default): the action a = μ(x) + σn is drawn at the learning step and held (zero-order hold);
- ``"control"``: the mean μ(x(t)) is evaluated at every control step (2 ms) and only the exploration noise σn is
  held for the learning step. The noise-free controller is then a time-invariant feedback law — the closed loop is
  autonomous, so a learned gait can have a periodic orbit with a proper return map (ch. 3.5.4); under ``"learn"``
  the policy clock beats against the ≈0.5 s stride and no orbit is exactly periodic. The actor's eligibility then
  uses the features averaged over the learning step (:attr:`Walker.features_mean`), the sensitivity of the
  applied actions to W. Learning in this mode can converge to *standing still*, which the success criterion
  accepts (the README's measurements), so it is not the default.

The per-control-step work (policy mean, CPG, knee state machine) runs compiled (:mod:`synergy_cpg_biped.compiled`),
one call per control step between the ``mj_step`` calls.

The learning step is not printed in the dissertation; 20 ms is our choice (the README's deviations table gives the
measurements behind it). A shorter step holds the exploration noise n(t) of eq. 3.6 for less time, and the neurons
(τ_CPG = 41 ms) low-pass it further, so it moves the robot less.

Observation x = (θ_hip^l + θ_p, θ̇_hip^l + θ̇_p, θ_hip^r + θ_p, θ̇_hip^r + θ̇_p) (ch. 3.4.1). Reward r = 0.05·max(0, v)
with v the body's forward speed, averaged over the learning step (eq. 3.23); after a fall r = −1 for 0.5 s and the
trial ends. A fall: hip height below ``fall_height`` or |θ_p| above ``fall_pitch``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.learning import NGnet
from synergy_cpg_biped.compiled import control_step
from synergy_cpg_biped.cpg import CPG, CPGParams
from synergy_cpg_biped.features import geometry, hip_ngnet
from synergy_cpg_biped.knee import DEG, KneeParams, KneeStateMachine, Phase
from synergy_cpg_biped.model import load_model

FloatArray = NDArray[np.float64]
_NO_WEIGHTS = np.zeros((1, 4))


@dataclass(frozen=True)
class WalkerParams:
    """The simulated trial: time steps, speed gain, falls and their penalty, start state, CPG and knees."""

    control_dt: float = 0.002
    learn_dt: float = 0.02
    trial_seconds: float = 10.0
    k_v: float = 0.05
    fall_penalty: float = -1.0
    fall_penalty_seconds: float = 0.5
    fall_height: float = 0.25
    fall_pitch: float = math.pi / 3
    policy_rate: str = "learn"
    """"learn" (zero-order hold of the action) or "control" (mean at every control step); see the module doc."""
    v0_range: tuple[float, float] = (0.05, 0.20)
    """[m/s] initial forward speed, uniform (ch. 3.5.3)."""
    init_posture: tuple[float, float, float, float, float] = (5.5 * DEG, -5.5 * DEG, 0.0, 20.5 * DEG, 0.0)
    """(θ_hip^l, θ_hip^r, θ_p, θ_knee^l, θ_knee^r) [rad] (ch. 3.5.3)."""
    cpg: CPGParams = field(default_factory=CPGParams)
    knee: KneeParams = field(default_factory=KneeParams)


class Walker:
    """The task: ``reset(rng)`` → x, then ``advance(a)`` → (x', r, done) once per learning step."""

    def __init__(self, params: WalkerParams | None = None, model: mujoco.MjModel | None = None) -> None:
        self.params = p = params or WalkerParams()
        if p.policy_rate not in ("learn", "control"):
            raise ValueError(f"policy_rate must be 'learn' or 'control', got {p.policy_rate!r}")
        self.model = model if model is not None else load_model()
        self.data = mujoco.MjData(self.model)
        self.nstep = max(1, round(p.control_dt / self.model.opt.timestep))
        self.n_ctrl = max(1, round(p.learn_dt / p.control_dt))
        self.dt_ctrl = self.nstep * self.model.opt.timestep
        self.dt = self.n_ctrl * self.dt_ctrl
        self.max_steps = round(p.trial_seconds / self.dt)
        self.penalty_steps = round(p.fall_penalty_seconds / self.dt)
        self.cpg = CPG(p.cpg)
        self.knees = KneeStateMachine(p.knee)
        self.sole_ids = (self.model.geom("sole_l").id, self.model.geom("sole_r").id)
        self.steps = 0
        self.fell = False
        self._penalty_left = 0
        self.touchdown_log: list[tuple[float, int, float]] = []
        """(time, leg 0=left 1=right, step length x_touching − x_other) at each foot-switch rising edge."""
        net = hip_ngnet()
        self.n_features = net.n_features
        self._set_geometry(net)
        self._mu = np.zeros(4)
        self._offset = np.zeros(4)
        self._bsum = np.zeros(net.n_features)
        self.mean_weights: FloatArray | None = None
        """W (K, 4) of the policy mean, read at every control step under policy_rate "control" (set_mean)."""
        self.accumulate_features = False
        self.features_mean: FloatArray = np.zeros(net.n_features)
        """b(x(t)) averaged over the last learning step's control steps (policy_rate "control", when accumulating)."""
        self._cpg_p = self.cpg.coefficients()
        self._knee_p = self.knees.coefficients()
        self._flags = np.zeros(2, dtype=np.int64)
        self._args: tuple[Any, ...] = ()
        self._bind()

    def _bind(self) -> None:
        """The compiled step's argument tuple: views of MjData's arrays and the controller state, built once (MjData
        attribute access makes a new view each time, ≈1 µs apiece, which per control step cost more than the step)."""
        d, kn = self.data, self.knees
        centers, inv_sigma, starts, counts = self._geom
        W = self.mean_weights if self.mean_weights is not None else _NO_WEIGHTS
        self._flags[:] = [self.mean_weights is not None, self.accumulate_features and self.mean_weights is not None]
        self._args = (d.qpos, d.qvel, d.sensordata, d.ctrl, self._offset, self._flags, W, self._factors, centers,
                      inv_sigma, starts, counts, self._bsum, self._mu, self.params.cpg.v_max, self.cpg.s,
                      self._cpg_p, kn.phase_array, kn.filter_array, kn.contact_array, kn.touchdown_array,
                      self._knee_p, self.dt_ctrl)

    def use_features(self, net: NGnet) -> None:
        """Evaluate the policy mean (policy_rate "control") on ``net`` — same grid, e.g. another basis width."""
        if net.n_features != self.n_features:
            raise ValueError(f"use_features: expected an NGnet of {self.n_features} bases, got {net.n_features}")
        self._set_geometry(net)
        self._bind()

    def _set_geometry(self, net: NGnet) -> None:
        self._geom = geometry(net)
        self._factors = np.zeros(self._geom[0].size)

    def set_mean(self, weights: FloatArray | None, accumulate: bool = False) -> None:
        """The policy mean W (K, 4) that policy_rate "control" evaluates every control step (kept by reference:
        in-place updates of W between learning steps take effect); ``accumulate`` fills :attr:`features_mean`."""
        if weights is not None:
            if self.params.policy_rate != "control":
                raise ValueError("set_mean needs policy_rate='control' (under 'learn' pass the action to advance)")
            if weights.shape != (self.n_features, 4) or weights.dtype != np.float64:
                raise ValueError(f"weights: expected float64 ({self.n_features}, 4), got {weights.dtype} "
                                 f"{weights.shape}")
        self.mean_weights = weights
        self.accumulate_features = accumulate
        self._bind()

    def reset(self, rng: np.random.Generator | None = None, v0: float | None = None) -> FloatArray:
        """Initial posture and forward speed of ch. 3.5.3; returns x."""
        p, m, d = self.params, self.model, self.data
        mujoco.mj_resetData(m, d)
        hl, hr, pitch, kl, kr = p.init_posture
        d.qpos[2:7] = [pitch, hl, kl, hr, kr]
        mujoco.mj_kinematics(m, d)
        low = min(d.geom_xpos[g][2] - m.geom_size[g][0] for g in self.sole_ids)
        d.qpos[1] = -low
        if v0 is None:
            v0 = float((rng or np.random.default_rng()).uniform(*p.v0_range))
        d.qvel[0] = v0
        d.ctrl[:] = [hl, kl, hr, kr]
        mujoco.mj_forward(m, d)
        self.cpg.reset()
        contacts = self._contacts()
        self.knees.reset((Phase.SWING, Phase.PUSH), (kl, kr), contacts)
        self.steps, self.fell, self._penalty_left = 0, False, 0
        self.touchdown_log = []
        return self.observe()

    def _contacts(self) -> tuple[bool, bool]:
        s = self.data.sensordata
        return bool(s[0] > 0.0), bool(s[1] > 0.0)

    def observe(self) -> FloatArray:
        q, v = self.data.qpos, self.data.qvel
        return np.array([q[3] + q[2], v[3] + v[2], q[5] + q[2], v[5] + v[2]])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def advance(self, action: ArrayLike) -> tuple[FloatArray, float, bool]:
        """One learning step with the action a (4,) held: under policy_rate "learn" a is the whole action, under
        "control" the offset (the exploration noise) added to the mean μ(x(t)) of :meth:`set_mean` at every control
        step (the whole action when no mean is set). Returns (x', r, done)."""
        p = self.params
        self.steps += 1
        if self._penalty_left > 0:  # fallen: the −1 punishment runs for fall_penalty_seconds, then the trial ends
            self._penalty_left -= 1
            mujoco.mj_step(self.model, self.data, nstep=self.nstep * self.n_ctrl)
            return self.observe(), p.fall_penalty, self._penalty_left == 0
        m, d = self.model, self.data
        qpos = d.qpos
        x_start = float(qpos[0])
        old = self.knees.touchdowns
        self._offset[:] = np.asarray(action, dtype=np.float64).ravel()
        accumulate = bool(self._flags[1])  # set by set_mean: accumulating, with a mean to accumulate for
        if accumulate:
            self._bsum[:] = 0.0
        step, ctrl_step, nstep = mujoco.mj_step, self.control_step, self.nstep
        for _ in range(self.n_ctrl):
            ctrl_step()
            step(m, d, nstep=nstep)
        if accumulate:
            np.multiply(self._bsum, 1.0 / self.n_ctrl, out=self.features_mean)
        if self.knees.touchdowns != old:
            self._log_touchdowns(old)
        speed = (float(qpos[0]) - x_start) / self.dt
        if qpos[1] + self._hip0 < p.fall_height or abs(qpos[2]) > p.fall_pitch:
            self.fell = True
            self._penalty_left = self.penalty_steps - 1
            return self.observe(), p.fall_penalty, self._penalty_left <= 0
        return self.observe(), p.k_v * max(0.0, speed), self.steps >= self.max_steps

    def control_step(self) -> None:
        """Sensors → servo targets for one control step (the compiled step; see the module docstring)."""
        control_step(*self._args)

    _hip0 = 0.4
    """Hip height at qpos z = 0 (the body's MJCF position)."""

    def _log_touchdowns(self, old: list[int]) -> None:
        d = self.data
        xs = [d.geom_xpos[g][0] for g in self.sole_ids]
        for leg in (0, 1):
            if self.knees.touchdowns[leg] != old[leg]:
                self.touchdown_log.append((self.time, leg, float(xs[leg] - xs[1 - leg])))


class ReferenceWalker(Walker):
    """The walker with the per-control-step controller in plain Python (:class:`CPG`, :class:`KneeStateMachine`:
    the reference implementations) instead of the compiled step; without a policy mean only. For tests (the same
    closed loop bit for bit) and the speed benchmark."""

    def set_mean(self, weights: FloatArray | None, accumulate: bool = False) -> None:
        if weights is not None:
            raise ValueError("ReferenceWalker has no policy mean; use Walker")
        super().set_mean(None)

    def control_step(self) -> None:
        qpos, sens, ctrl = self._args[0], self._args[2], self._args[3]  # MjData views, made once (as Walker)
        vmax = self.params.cpg.v_max
        # eq. 3.4 as cpg.feedback, but with scalar math.atan: numpy's vectorised arctan differs from it in the last
        # bit, and this reference must match the compiled step (which uses math.atan) bit for bit
        v = [vmax * (2.0 / math.pi) * math.atan(0.5 * math.pi * float(a)) for a in self._offset]
        th_l, th_r = self.cpg.step(v, self.dt_ctrl)
        kn_l, kn_r = self.knees.update(qpos[3], qpos[5], sens[0] > 0.0, sens[1] > 0.0,
                                       self.dt_ctrl)
        ctrl[0], ctrl[1], ctrl[2], ctrl[3] = th_l, kn_l, th_r, kn_r


def rollout(walker: Walker, policy: object | None = None, v0: float = 0.1,
            rng: np.random.Generator | None = None) -> tuple[float, bool, float]:
    """Run one trial with a fixed map x → a (``policy(x)``; zeros when None): (return, fell, distance)."""
    x = walker.reset(v0=v0)
    x0 = float(walker.data.qpos[0])
    total, done = 0.0, False
    while not done:
        a = np.zeros(4) if policy is None else np.asarray(policy(x))  # type: ignore[operator]
        x, r, done = walker.advance(a)
        total += r * walker.dt
    return total, walker.fell, float(walker.data.qpos[0]) - x0
