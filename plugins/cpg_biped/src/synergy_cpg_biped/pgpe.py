"""PGPE with symmetric sampling (Sehnke et al. 2010) over the compact feedback of :mod:`synergy_cpg_biped.feedback`.

Parameter-space exploration: each trial runs one sampled parameter vector θ = μ ± ε, ε ~ N(0, diag σ²), as a
deterministic controller for the whole trial (no action noise, no per-step learning). Trials come in symmetric
pairs (μ + ε, μ − ε) from the same start speed v0 ~ U(0.05, 0.20) m/s, so the pair's difference measures the
direction ε and not the start. After each pair, with the pair's returns r⁺, r⁻ (the trial's ∫ r dt, the reward of
eq. 3.23 and the fall penalty, as for the actor-critic), the best return so far m and a moving-average baseline b
(the normalised update of Sehnke et al., sec. 2.3–2.4):

    μ ← μ + α_μ ε (r⁺ − r⁻) / (2m − r⁺ − r⁻)
    σ ← σ + α_σ ((r⁺ + r⁻)/2 − b) / (m − b) · (ε² − σ²) / σ,     b ← b + α_b ((r⁺ + r⁻)/2 − b)

σ is kept in [σ_min, σ_max]. Success is the printed rule on the trials as run (10 successive trials without a fall,
each with its own sampled θ), counted by :func:`synergy_cpg_biped.learning.record_trials`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.learning import LearningResult, record_trials, success_distance_of

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PGPEConfig:
    """PGPE's options: the rates (Sehnke et al. 2010 use α_μ = 0.2, α_σ = 0.1), the initial exploration and its
    bounds. The README says how the defaults were picked on the tuning seeds."""

    sigma_init: float = 0.3
    """Initial exploration σ of every feedback parameter (the feedback's inputs are scaled to order 1)."""
    alpha_mu: float = 0.2
    """Learning rate of the mean μ (Sehnke et al.'s 0.2); with ``normalise = "std"`` a step moves μ by about
    α_μ σ."""
    alpha_sigma: float = 0.05
    """Learning rate of σ (half Sehnke et al.'s 0.1); 0 keeps σ at ``sigma_init``."""
    alpha_baseline: float = 0.1
    sigma_min: float = 0.05
    sigma_max: float = 2.0
    normalise: str = "std"
    """How the return differences are scaled: "std" by a running RMS of (r⁺ − r⁻)/2 (a step of about α_μ σ
    whatever the reward's scale), "best" as Sehnke et al. (by 2m − r⁺ − r⁻; tiny steps while most trials fall)."""

    def __post_init__(self) -> None:
        if not (self.sigma_init > 0 and self.alpha_mu > 0 and self.alpha_sigma >= 0 and 0 < self.alpha_baseline <= 1
                and 0 < self.sigma_min <= self.sigma_init <= self.sigma_max):
            raise ValueError(f"PGPE parameters: need sigma_init, alpha_mu > 0, alpha_sigma >= 0, "
                             f"0 < alpha_baseline <= 1, 0 < sigma_min <= sigma_init <= sigma_max; got {self}")


class PGPELearner:
    """Symmetric-sampling PGPE on a :class:`FeedbackWalker`; the same ``run``/``run_iter`` as :class:`CPGLearner`."""

    algorithm = "pgpe"

    def __init__(self, walker: FeedbackWalker, params: PGPEConfig | None = None, seed: int = 0,
                 success_distance: float = 0.0) -> None:
        self.walker, self.params = walker, params or PGPEConfig()
        self.success_distance = success_distance_of(success_distance)
        self.rng = np.random.default_rng(seed)
        self.mu = np.zeros(N_PARAMS)
        self.sigma = np.full(N_PARAMS, self.params.sigma_init)
        self.baseline: float | None = None
        self.best = -np.inf
        self.scale2 = 0.0
        self._eps = np.zeros(N_PARAMS)
        self._v0 = 0.0
        self._r_plus = 0.0
        self._half = 0

    @property
    def theta(self) -> FloatArray:
        """[μ (10), σ (10)]: the learned feedback (μ) and the exploration left."""
        return np.concatenate([self.mu, self.sigma])

    def trial(self) -> tuple[float, bool, float, int]:
        """One trial (the first or second half of a symmetric pair): (∫ r dt, fell, distance [m], learning steps)."""
        w = self.walker
        if self._half == 0:
            self._eps = self.sigma * self.rng.standard_normal(N_PARAMS)
            self._v0 = float(self.rng.uniform(*w.params.v0_range))
        sign = 1.0 if self._half == 0 else -1.0
        w.set_feedback(self.mu + sign * self._eps)
        ret, fell, dist, n = _rollout(w, self._v0)
        if self._half == 0:
            self._r_plus, self._half = ret, 1
        else:
            self._update(self._r_plus, ret)
            self._half = 0
        return ret, fell, dist, n

    def _update(self, r_plus: float, r_minus: float) -> None:
        p, eps = self.params, self._eps
        self.best = max(self.best, r_plus, r_minus)
        mean, half_diff = 0.5 * (r_plus + r_minus), 0.5 * (r_plus - r_minus)
        if self.baseline is None:
            self.baseline, self.scale2 = mean, max(half_diff ** 2, 1e-12)
        if p.normalise == "best":
            denom, spread = 2.0 * self.best - r_plus - r_minus, self.best - self.baseline
        else:
            self.scale2 += p.alpha_baseline * (half_diff ** 2 - self.scale2)
            denom = spread = float(np.sqrt(self.scale2))
            denom *= 2.0
        if denom > 1e-12:
            self.mu += p.alpha_mu * eps * (r_plus - r_minus) / denom
        if spread > 1e-12:
            s = self.sigma
            self.sigma = np.clip(s + p.alpha_sigma * (mean - self.baseline) / spread * (eps ** 2 - s ** 2) / s,
                                 p.sigma_min, p.sigma_max)
        self.baseline += p.alpha_baseline * (mean - self.baseline)

    def run(self, trials: int, stop_at_success: bool = False) -> LearningResult:
        return self.run_iter(range(trials), stop_at_success)

    def run_iter(self, trials: Iterable[int], stop_at_success: bool = False) -> LearningResult:
        """Run the trials of ``trials`` (fewer if ``stop_at_success``); ``theta`` is [μ, σ] at the end."""
        res = record_trials(self.trial, trials, stop_at_success, self.success_distance)
        res.theta = self.theta
        return res


def _rollout(w: FeedbackWalker, v0: float) -> tuple[float, bool, float, int]:
    w.reset(v0=v0)
    x0 = float(w.data.qpos[0])
    zero = np.zeros(4)
    total, done, n = 0.0, False, 0
    while not done:
        _, r, done = w.advance(zero)
        total, n = total + r * w.dt, n + 1
    return total, w.fell, float(w.data.qpos[0]) - x0, n
