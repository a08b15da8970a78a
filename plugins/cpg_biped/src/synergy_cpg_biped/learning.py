"""Learning the CPG feedback: actor-critic (Kimura & Kobayashi 1998; eq. 3.11–3.15) and a value-function baseline.

Both use the NGnet of ch. 3.5.1 (12×8×12×8 = 9216 bases over the hip states) for the critic and the policy mean,
and the continuous-time TD critic (eq. 3.11–3.12) of :mod:`pipeline.learning`, with τ = 1, α = 50, κ^c = 0.1.

- ``actor_critic``: :class:`pipeline.learning.ContinuousActorCritic` with the Gaussian policy of eq. 3.5–3.6,
  sigmoid σ (eq. 3.22), β^μ = 20, κ^μ = κ^σ = 1 s (ch. 3.5.2); σ fixed at 0.3 (β^σ = 0, see
  :class:`LearningConfig` for why the printed β^σ = 10 is not used).
- ``value_function``: the continuous actor-critic of Doya (2000, sec. 5), the method the dissertation compares
  against (Fig. 3.5): the actor follows the instantaneous TD error, ẇ = η δ(t) n(t) b(x) / σ, with no actor
  eligibility trace (it relies on V being a Markov value function) and fixed exploration σ. η = β^μ and
  σ = 0.3 (the actor-critic's σ) are our choices; the dissertation gives neither.

A trial ends after ``trial_seconds`` or 0.5 s after a fall. Its end is a time limit, not a terminal state: the
TD error of the last step bootstraps with V(x(t+Δt)) like every other step (Doya's continuous TD has no terminal
states). Using V = 0 there, as an earlier version did, gave δ = r − V/Δt at the last step: +15…+30 after every fall
(V ≈ −0.2, Δt = 10 ms), which credited the actions just before the fall with a large *positive* TD error, and
−10 at the end of every walking trial. While the robot lies fallen (the 0.5 s of r = −1) its actions have no effect:
the policy acts with its mean, and the actor's traces decay and keep being credited with δ (the fall is the
earlier actions' doing) but get no new ∂ln π/∂w term (``explore=False``). Success is the first time 10 successive
trials end without a fall (ch. 3.5.3). ``trials_to_success`` counts trials up to and including the 10th.
That criterion also accepts standing still; ``success_distance`` > 0 [m] makes a trial count only if the body
also travelled at least that far (a stricter criterion of ours, off by default).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from pipeline.learning import ContinuousActorCritic, ContinuousTDCritic, GaussianPolicy
from synergy_cpg_biped.fast import FastActorCritic
from synergy_cpg_biped.features import COUNTS, HIGHS, LOWS, hip_ngnet
from synergy_cpg_biped.walker import Walker

FloatArray = NDArray[np.float64]
__all__ = ["COUNTS", "HIGHS", "LOWS", "SUCCESS_RUN", "WALK_DISTANCE", "CPGLearner", "LearningConfig", "LearningResult",
           "hip_ngnet", "record_trials", "trials_to_streak"]
SUCCESS_RUN = 10
WALK_DISTANCE = 1.0
"""[m] the walking criterion reported beside the printed one: 10 successive trials without a fall that each travel
at least this far (0.1 m/s over a 10 s trial; a robot standing still covers ≈0.2 m)."""


@dataclass(frozen=True)
class LearningConfig:
    """The NGnet learners' options: the rates and time constants of ch. 3.5.2 and the initial exploration."""

    tau: float = 1.0
    alpha: float = 50.0
    beta_mu: float = 20.0
    beta_sigma: float = 0.0
    """β^σ, the learning rate of the exploration weights w^σ (eq. 3.16); 0 keeps σ at its initial value. The
    dissertation prints 10; the README's deviations table says why the default keeps σ fixed."""
    kappa_c: float = 0.1
    kappa_mu: float = 1.0
    kappa_sigma: float = 1.0
    ws_init: float = -0.85
    """Initial w^σ (not printed), which sets the initial exploration σ = σ_max / (1 + e^(−w^σ)): the default −0.85
    gives σ ≈ 0.30 with σ_max = 1 (the README says how it was chosen)."""
    sigma_max: float = 1.0
    """Upper bound of σ: σ = σ_max / (1 + e^(−w^σ)). 1 is eq. 3.22; below 1 (with ``ws_init`` raised to start at
    the same σ) a learned σ (β^σ > 0) can only come down from near its start (not printed; fast learner only)."""
    vf_sigma: float = 0.3
    """Fixed exploration σ of the value-function baseline (the same as the actor-critic's)."""
    basis_width: float = 1.0
    """Width of the NGnet's Gaussians in grid spacings (the basis size s_k of eq. 3.20 is not printed)."""


@dataclass
class LearningResult:
    """One learning run: return, fall and distance per trial, the first success, the final θ and critic."""

    returns: list[float] = field(default_factory=list)
    falls: list[bool] = field(default_factory=list)
    distances: list[float] = field(default_factory=list)
    trials_to_success: int | None = None
    theta: FloatArray = field(default_factory=lambda: np.zeros(0))
    critic: FloatArray = field(default_factory=lambda: np.zeros(0))
    env_steps: int = 0


def success_distance_of(value: float) -> float:
    """A learner's ``success_distance`` [m] (the walking criterion's distance per trial; 0: the printed criterion),
    checked: ``ValueError`` unless >= 0."""
    if not value >= 0:
        raise ValueError(f"success_distance must be >= 0 m, got {value}")
    return float(value)


def record_trials(trial: Callable[[], tuple[float, bool, float, int]], trials: Iterable[int], stop_at_success: bool,
                  success_distance: float = 0.0) -> LearningResult:
    """Run ``trial()`` once per item of ``trials`` and record it; the success rule of ch. 3.5.3 (the first streak of
    :data:`SUCCESS_RUN` trials without a fall, each also travelling ``success_distance`` [m]); stop there if asked.
    Shared by every learner of the plugin; :func:`trials_to_streak` recounts a record under another distance."""
    res = LearningResult()
    streak = 0
    for i, _ in enumerate(trials):
        ret, fell, dist, n = trial()
        res.returns.append(ret)
        res.falls.append(fell)
        res.distances.append(dist)
        res.env_steps += n
        streak = 0 if fell or dist < success_distance else streak + 1
        if streak >= SUCCESS_RUN and res.trials_to_success is None:
            res.trials_to_success = i + 1
            if stop_at_success:
                break
    return res


def trials_to_streak(falls: Sequence[bool], distances: Sequence[float], min_distance: float = 0.0) -> int | None:
    """Trials up to and including the first :data:`SUCCESS_RUN` successive trials that each end without a fall and
    travel at least ``min_distance`` [m] (the printed criterion at 0); None if the record has no such streak."""
    streak = 0
    for i, (fell, dist) in enumerate(zip(falls, distances, strict=True)):
        streak = 0 if fell or dist < min_distance else streak + 1
        if streak >= SUCCESS_RUN:
            return i + 1
    return None


class CPGLearner:
    """Runs trials on a :class:`Walker`, learning online at every learning step."""

    def __init__(self, walker: Walker, algorithm: str = "actor_critic", params: LearningConfig | None = None,
                 seed: int = 0, fast: bool = True, success_distance: float = 0.0) -> None:
        self.success_distance = success_distance_of(success_distance)
        if algorithm not in ("actor_critic", "value_function"):
            raise ValueError(f"algorithm must be 'actor_critic' or 'value_function', got {algorithm!r}")
        if not fast and walker.params.policy_rate != "learn":
            raise ValueError("policy_rate 'control' is implemented on FastActorCritic only (fast=True)")
        if algorithm == "value_function" and not fast:
            raise ValueError("the value-function baseline is implemented on FastActorCritic only (fast=True)")
        self.walker, self.algorithm = walker, algorithm
        self.params = lp = params or LearningConfig()
        if not fast and lp.sigma_max != 1.0:
            raise ValueError("sigma_max != 1 is implemented on FastActorCritic only (fast=True)")
        self.rng = np.random.default_rng(seed)
        self.net = hip_ngnet(lp.basis_width)
        k, dt = self.net.n_features, walker.dt
        self.fast = fast
        if fast:
            self.ac = FastActorCritic(k, 4, dt, lp.tau, lp.alpha, lp.kappa_c, lp.beta_mu, lp.beta_sigma,
                                      lp.kappa_mu, lp.kappa_sigma, sigma_max=lp.sigma_max)
            self.ac.ws[:] = lp.ws_init
            if walker.params.policy_rate == "control":
                walker.use_features(self.net)
                walker.set_mean(self.ac.W, accumulate=True)
        else:  # the library classes (slower); the same steps except that they keep exploring while fallen
            self.critic = ContinuousTDCritic(k, alpha=lp.alpha, tau=lp.tau, kappa=lp.kappa_c, dt=dt)
            self.policy = GaussianPolicy(k, n_actions=4)
            self.actor = ContinuousActorCritic(self.policy, self.critic,
                                               rates=self.policy.blockwise(lp.beta_mu, lp.beta_sigma),
                                               kappa=self.policy.blockwise(lp.kappa_mu, lp.kappa_sigma))
            self.actor.theta[k * 4:] = lp.ws_init

    @property
    def theta(self) -> FloatArray:
        """Policy parameters [W row-major (9216×4), w^σ (4)] (w^σ unused by the value-function baseline)."""
        return self.ac.theta if self.fast else self.actor.theta

    @property
    def critic_weights(self) -> FloatArray:
        return self.ac.wc if self.fast else self.critic.weights

    def trial(self) -> tuple[float, bool, float, int]:
        """One learning trial: (accumulated reward ∫ r dt, fell, distance [m], learning steps)."""
        w, net, rng = self.walker, self.net, self.rng
        x = w.reset(rng)
        x0 = float(w.data.qpos[0])
        phi = net(x)
        total, done, n = 0.0, False, 0
        if self.walker.params.policy_rate == "control":
            return self._trial_control(phi, x0)
        if self.algorithm == "actor_critic":
            ac: FastActorCritic | ContinuousActorCritic = self.ac if self.fast else self.actor
            ac.reset()
            while not done:
                explore = not w.fell
                a = np.asarray(ac.act(phi, rng)) if explore or not self.fast else phi @ self.ac.W
                x, r, done = w.advance(a)
                phi_next = net(x)
                if self.fast:
                    self.ac.step(phi, a, r, phi_next, False, explore=explore)
                else:
                    ac.step(phi, a, r, phi_next, False)
                phi, total, n = phi_next, total + r * w.dt, n + 1
        else:
            fac = self.ac
            fac.reset()
            sigma = self.params.vf_sigma
            eta = self.params.beta_mu * w.dt / sigma
            while not done:
                explore = not w.fell
                noise = rng.standard_normal(4)
                a = phi @ fac.W + sigma * noise
                x, r, done = w.advance(a)
                phi_next = net(x)
                delta = fac.critic_step(phi, r, phi_next, False)
                if explore:
                    fac.rank1_mean_update(eta * delta, noise, phi)
                phi, total, n = phi_next, total + r * w.dt, n + 1
        return total, w.fell, float(w.data.qpos[0]) - x0, n

    def _trial_control(self, phi: FloatArray, x0: float) -> tuple[float, bool, float, int]:
        """:meth:`trial` under the walker's policy rate "control": the walker adds μ(x(t)) every control step, the
        learner draws the held noise σn and credits it to the step's averaged features."""
        w, net, rng, fac = self.walker, self.net, self.rng, self.ac
        fac.reset()
        total, done, n = 0.0, False, 0
        ac = self.algorithm == "actor_critic"
        sigma = fac.sigma() if ac else np.full(4, self.params.vf_sigma)
        eta = self.params.beta_mu * w.dt / self.params.vf_sigma
        zero = np.zeros(4)
        while not done:
            explore = not w.fell
            noise = rng.standard_normal(4)
            if ac:
                sigma = fac.sigma()
            x, r, done = w.advance(sigma * noise if explore else zero)
            phi_next = net(x)
            if ac:
                fac.step(phi, sigma * noise, r, phi_next, False, explore=explore, actor_features=w.features_mean)
            else:
                delta = fac.critic_step(phi, r, phi_next, False)
                if explore:
                    fac.rank1_mean_update(eta * delta, noise, w.features_mean)
            phi, total, n = phi_next, total + r * w.dt, n + 1
        return total, w.fell, float(w.data.qpos[0]) - x0, n

    def run(self, trials: int, stop_at_success: bool = False) -> LearningResult:
        """Run ``trials`` learning trials (fewer if ``stop_at_success``)."""
        return self.run_iter(range(trials), stop_at_success)

    def run_iter(self, trials: Iterable[int], stop_at_success: bool = False) -> LearningResult:
        """Like :meth:`run` over an iterable (e.g. a progress bar). BLAS runs single-threaded inside: the per-step
        9216×4 rank-1 updates are far too small to share, and a multi-threaded OpenBLAS on a loaded 2-core machine
        made a learning trial ≈30× slower (108 s instead of ≈4 s for 100 trials)."""
        with threadpool_limits(limits=1, user_api="blas"):
            return self._run_iter(trials, stop_at_success)

    def _run_iter(self, trials: Iterable[int], stop_at_success: bool) -> LearningResult:
        res = record_trials(self.trial, trials, stop_at_success, self.success_distance)
        res.theta = self.theta.copy()
        res.critic = self.critic_weights.copy()
        return res

    def mean_action(self, x: FloatArray) -> FloatArray:
        """μ(x) of the current policy (the deterministic controller for evaluation and analysis)."""
        w = self.theta[: self.net.n_features * 4].reshape(self.net.n_features, 4)
        out: FloatArray = self.net(x) @ w
        return out
