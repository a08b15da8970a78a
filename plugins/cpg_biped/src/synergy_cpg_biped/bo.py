"""Bayesian optimisation of the compact feedback θ, exploiting a θ that walks (Calandra et al. 2014/2016).

The same task and feedback structure as :mod:`synergy_cpg_biped.pgpe` (θ: the 10 parameters of
:mod:`synergy_cpg_biped.feedback`, one θ per trial, run as a deterministic controller, start speed v0 ~ U(0.05, 0.20)
m/s drawn per trial). The learner's own objective (a surrogate; the reward and the success rule reported stay the
task's) favours walking distance without a fall:

    y = time_weight · t_up / T + clip(distance, −1, max_distance) − fall_cost · fell

with t_up the time before a fall (T, the trial length, without one) and the distance in metres: a late fall is
better than an early one (the GP has a slope to climb where nearly every trial falls), and standing still
(≈ 0.2 m) is worth much less than a walk. Each trial:

1. **exploit** — if some θ already tried has a walk rate (walks + 1) / (trials + 1 + exploit_prior) of at least
   ``exploit_rate`` (a walk: a trial without a fall that travelled ``walk_distance``; a θ that walked once has
   2 / 2.25), run it again (the highest rate; ties: the most trials, then the later θ). This is how 10 successive
   trials without a fall come: a walking θ is repeated while it keeps walking; a θ whose first trial fell is never
   run again.
2. otherwise **explore** — the first ``n_init`` trials draw θ ~ N(0, init_scale²) (θ = 0, the oscillator alone,
   first); then a Gaussian process (constant × Matérn 5/2, one length scale per parameter with ``ard``, plus a noise
   term, since v0 varies per trial; scikit-learn) over the observed (θ, y) picks the θ of largest expected
   improvement over the best posterior mean at an observed θ, among candidates drawn by the learner's RNG — a share
   ``local_share`` around that θ (N(θ_best, local_scale²)), the rest from the initial design's law — then refined
   once around the best candidate. θ stays within ±``bound``.

The GP's hyperparameters are refitted every ``refit_every`` explore steps (kept in between); it keeps at most
``max_points`` observations (the best third and the most recent rest), so a run of 1000 trials stays cheap.
Deterministic given the seed.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Kernel, Matern, WhiteKernel

from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.learning import WALK_DISTANCE, LearningResult, record_trials, success_distance_of
from synergy_cpg_biped.pgpe import _rollout

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BOConfig:
    """The Bayesian optimiser's options; the README says how the defaults were picked on the tuning seeds."""

    n_init: int = 10
    """Trials of the initial design before the GP is used (θ = 0 first, then N(0, init_scale²))."""
    init_scale: float = 0.7
    bound: float = 2.0
    """θ is kept in [−bound, bound]^10."""
    local_scale: float = 0.2
    """Spread of the candidates drawn around the best observed θ."""
    local_share: float = 0.5
    """Share of the candidates drawn around the best observed θ (the rest from the initial design's law)."""
    length_scale_min: float = 0.05
    """Lower bound of the Matérn length scales (θ units)."""
    n_candidates: int = 1000
    xi: float = 0.01
    """Expected-improvement margin [m]."""
    walk_distance: float = WALK_DISTANCE
    """[m] a walk: a trial without a fall that travelled this far."""
    exploit_rate: float = 0.8
    """A θ is exploited (run again) while its walk rate (:meth:`BOLearner.walk_rate`) is at least this."""
    exploit_prior: float = 0.25
    """Pseudo-count of failures in the walk rate."""
    fall_cost: float = 2.0
    time_weight: float = 2.0
    max_distance: float = 5.0
    ard: bool = True
    """One Matérn length scale per parameter (True) or one for all (False)."""
    context: bool = False
    """Model y over (θ, v0) — the start speed as a GP input — and rank θ by y averaged over low, middle and high
    v0 (False: v0 is part of the noise)."""
    refit_every: int = 5
    """Refit the kernel's hyperparameters every this many explore steps; 0: never (the kernel stays at
    ``length_scale``, ``noise``, unit signal variance of the normalised y)."""
    length_scale: float = 1.0
    """Initial (or, with refit_every = 0, fixed) Matérn length scale [θ units]."""
    noise: float = 0.1
    """Initial (or fixed) noise level of the normalised y."""
    max_points: int = 300

    def __post_init__(self) -> None:
        if not (self.n_init >= 2 and self.init_scale > 0 and self.bound > 0 and self.local_scale > 0
                and 0 <= self.local_share <= 1 and self.exploit_rate > 0 and self.exploit_prior > 0
                and 0 < self.length_scale_min < 20
                and self.n_candidates >= 10 and self.xi >= 0 and self.walk_distance >= 0 and self.fall_cost >= 0
                and self.time_weight >= 0 and self.max_distance > 0 and self.refit_every >= 0
                and self.length_scale > 0 and self.noise > 0
                and self.max_points >= self.n_init):
            raise ValueError(f"BO parameters: need n_init >= 2, positive scales, n_candidates >= 10, xi >= 0, "
                             f"refit_every >= 0, max_points >= n_init; got {self}")


def surrogate(params: BOConfig, up_fraction: float, distance: float, fell: bool) -> float:
    """The learner's objective y of one trial (module docstring): ``up_fraction`` = t_up / T, distance [m]."""
    return (params.time_weight * up_fraction + float(np.clip(distance, -1.0, params.max_distance))
            - params.fall_cost * float(fell))


class BOLearner:
    """Bayesian optimisation on a :class:`FeedbackWalker`; the same ``run``/``run_iter`` as :class:`PGPELearner`."""

    algorithm = "bo"

    def __init__(self, walker: FeedbackWalker, params: BOConfig | None = None, seed: int = 0,
                 success_distance: float = 0.0) -> None:
        self.walker, self.params = walker, params or BOConfig()
        self.success_distance = success_distance_of(success_distance)
        self.rng = np.random.default_rng(seed)
        self.thetas: list[FloatArray] = []
        """The distinct θ tried, in order; ``runs[i]`` holds (y, fell, distance) of each trial of ``thetas[i]``."""
        self.runs: list[list[tuple[float, bool, float]]] = []
        self._X: list[FloatArray] = []
        self._y: list[float] = []
        self._kernel: Kernel | None = None
        self._explored = 0
        self.exploited = 0
        """Trials that re-ran a walking θ."""

    @property
    def theta(self) -> FloatArray:
        """[θ* (10), 0 (10)]: the learned feedback θ* (the exploited θ, else the tried θ of best mean y); the zeros
        keep PGPE's [μ, σ] layout (no exploration is left in θ*)."""
        return np.concatenate([self.best_theta(), np.zeros(N_PARAMS)])

    def best_theta(self) -> FloatArray:
        inc = self._incumbent()
        if inc is not None:
            return self.thetas[inc].copy()
        if not self.thetas:
            return np.zeros(N_PARAMS)
        means = [np.mean([r[0] for r in runs]) for runs in self.runs]
        return self.thetas[int(np.argmax(means))].copy()

    def walk_rate(self, index: int) -> float:
        """(walks + 1) / (trials + 1 + exploit_prior) of ``thetas[index]``: a walk is a trial without a fall that
        travelled ≥ walk_distance (a θ that walked once: 2 / 2.25 with the default prior 0.25)."""
        runs = self.runs[index]
        walks = sum(1 for _, fell, dist in runs if not fell and dist >= self.params.walk_distance)
        return (walks + 1.0) / (len(runs) + 1.0 + self.params.exploit_prior)

    def _incumbent(self) -> int | None:
        """The θ to exploit: a tried θ whose walk rate is at least exploit_rate (the highest; ties: most trials)."""
        best, key = None, (self.params.exploit_rate, 0)
        for i, runs in enumerate(self.runs):
            if runs:
                k = (self.walk_rate(i), len(runs))
                if k >= key:
                    best, key = i, k
        return best

    def trial(self) -> tuple[float, bool, float, int]:
        """One trial: exploit the incumbent, or explore a new θ; (∫ r dt, fell, distance [m], learning steps)."""
        v0 = float(self.rng.uniform(*self.walker.params.v0_range))
        inc = self._incumbent()
        if inc is not None:
            index, theta = inc, self.thetas[inc]
            self.exploited += 1
        else:
            theta, index = self._propose(), len(self.thetas)
            self.thetas.append(theta)
            self.runs.append([])
            self._explored += 1
        self.walker.set_feedback(theta)
        ret, fell, dist, n = _rollout(self.walker, v0)
        w = self.walker
        t_up = max(n - w.penalty_steps, 0) * w.dt if fell else n * w.dt
        y = surrogate(self.params, t_up / w.params.trial_seconds, dist, fell)
        self.runs[index].append((y, fell, dist))
        lo, hi = w.params.v0_range
        self._X.append(np.r_[theta, (v0 - lo) / (hi - lo)] if self.params.context else theta.copy())
        self._y.append(y)
        return ret, fell, dist, n

    def _propose(self) -> FloatArray:
        p = self.params
        if not self.thetas:
            return np.zeros(N_PARAMS)
        if len(self.thetas) < p.n_init:
            return np.clip(p.init_scale * self.rng.standard_normal(N_PARAMS), -p.bound, p.bound)
        gp, X = self._fit()
        observed = X[:, :N_PARAMS]
        mu_obs, _ = self._predict(gp, observed)
        f_best = float(np.max(mu_obs))
        centre = observed[int(np.argmax(mu_obs))]
        half = round(p.local_share * p.n_candidates)
        cand = np.vstack([centre + p.local_scale * self.rng.standard_normal((half, N_PARAMS)),
                          p.init_scale * self.rng.standard_normal((p.n_candidates - half, N_PARAMS))])
        best = self._best_candidate(gp, np.clip(cand, -p.bound, p.bound), f_best)
        refine = best + 0.25 * p.local_scale * self.rng.standard_normal((p.n_candidates // 2, N_PARAMS))
        return self._best_candidate(gp, np.clip(np.vstack([best, refine]), -p.bound, p.bound), f_best)

    def _predict(self, gp: GaussianProcessRegressor, thetas: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and std of y at each θ (with ``context``: averaged over v0 at the range's ends and middle,
        the std's average an upper bound of the average's std)."""
        if not self.params.context:
            m, s = gp.predict(thetas, return_std=True)
            return m, s
        grid = (0.0, 0.5, 1.0)
        rows = np.vstack([np.c_[thetas, np.full(len(thetas), c)] for c in grid])
        m, s = gp.predict(rows, return_std=True)
        mean: FloatArray = m.reshape(len(grid), -1).mean(axis=0)
        std: FloatArray = s.reshape(len(grid), -1).mean(axis=0)
        return mean, std

    def _best_candidate(self, gp: GaussianProcessRegressor, cand: FloatArray, f_best: float) -> FloatArray:
        m, s = self._predict(gp, cand)
        s = np.maximum(s, 1e-9)
        z = (m - f_best - self.params.xi) / s
        ei = (m - f_best - self.params.xi) * norm.cdf(z) + s * norm.pdf(z)
        out: FloatArray = cand[int(np.argmax(ei))].copy()
        return out

    def _fit(self) -> tuple[GaussianProcessRegressor, FloatArray]:
        p = self.params
        X, y = np.asarray(self._X), np.asarray(self._y)
        if len(y) > p.max_points:  # the best third and the most recent rest
            top = np.argsort(y)[-(p.max_points // 3):]
            recent = np.arange(len(y) - (p.max_points - top.size), len(y))
            keep = np.union1d(top, recent)
            X, y = X[keep], y[keep]
        refit = p.refit_every > 0 and (self._kernel is None or self._explored % p.refit_every == 0)
        if self._kernel is None:
            scale = np.full(X.shape[1], p.length_scale) if p.ard else p.length_scale
            self._kernel = (ConstantKernel(1.0, (1e-2, 1e2)) * Matern(scale, (p.length_scale_min, 20.0), nu=2.5)
                            + WhiteKernel(p.noise, (1e-4, 10.0)))
        gp = GaussianProcessRegressor(self._kernel, normalize_y=True, optimizer="fmin_l_bfgs_b" if refit else None,
                                      random_state=int(self.rng.integers(2 ** 31)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gp.fit(X, y)
        self._kernel = gp.kernel_
        return gp, X

    def run(self, trials: int, stop_at_success: bool = False) -> LearningResult:
        return self.run_iter(range(trials), stop_at_success)

    def run_iter(self, trials: Iterable[int], stop_at_success: bool = False) -> LearningResult:
        """Run the trials of ``trials`` (fewer if ``stop_at_success``); ``theta`` is [θ*, 0] at the end."""
        res = record_trials(self.trial, trials, stop_at_success, self.success_distance)
        res.theta = self.theta
        return res
