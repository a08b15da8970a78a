"""CMA-ES over the compact feedback θ, with mirrored pairs and the mean exploited once it walks.

The same task and feedback structure as :mod:`synergy_cpg_biped.pgpe` (θ: the 10 parameters of
:mod:`synergy_cpg_biped.feedback`, one θ per trial, run as a deterministic controller, start speed v0 ~ U(0.05,
0.20) m/s). The search is the covariance-matrix-adaptation evolution strategy (:class:`synergy_cpg_biped.cma.CMAES`,
Hansen's default constants for n = 10) maximising the learner's own objective per trial (a surrogate:
the reward and the success rule reported stay the task's; the same form as :func:`synergy_cpg_biped.bo.surrogate`)

    y = time_weight · t_up / T + clip(distance, −1, max_distance) − fall_cost · fell

Each generation samples ``popsize`` θ = m + σ B D z as mirrored pairs (z, −z), all from one start speed drawn for
the generation (common random numbers: the ranking measures θ, not v0; ``shared_start = "pair"`` draws one per
pair); the weighted recombination of the better half moves m, and σ and C adapt by the evolution paths. Each
generation sees another start, so m climbs y averaged over v0. A search that converged (σ < ``restart_sigma``),
went ``stall_generations`` generations without a walking trial (15: a search stuck standing, its samples up but not
walking, is abandoned after 150 samples instead of 400) or ran ``restart_generations`` generations without its mean
walking 10 times in a row starts again from θ = 0.

**Exploit.** After every generation the new mean m is run as one trial (a probe). If the probe walked (no fall,
distance ≥ ``walk_distance``), m is run again and again while it keeps walking or its walk rate since it moved,
(walks + 1) / (trials + 1 + ``exploit_prior``), stays at least ``exploit_rate`` (0.8: a fall is forgiven after four
walks); once neither holds the exploitation ends and the search resumes from m. The trials of m are trials like
any other (counted by the success rule); they do not enter the CMA update. This is how the 10 successive trials
come: the exploration's own samples rarely string 10 together, the noise-free mean does once it walks from every
start. With ``exploit_samples`` (the default) a generation's sample that walked is exploited the same way at once
(its re-runs from fresh starts, outside the update; then the generation goes on): its walk already counts towards
the 10, and a walker found by the search need not wait for the mean to reach it.
Deterministic given the seed.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synergy_cpg_biped.cma import CMAES
from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.learning import SUCCESS_RUN, WALK_DISTANCE, LearningResult, record_trials, success_distance_of
from synergy_cpg_biped.pgpe import _rollout

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ESConfig:
    """CMA-ES's options; the README says how the defaults were picked on the tuning seeds."""

    sigma_init: float = 0.3
    """Initial step size σ (θ units; the feedback's inputs are scaled to order 1)."""
    popsize: int = 10
    """θ per generation, an even number (mirrored pairs); Hansen's default for n = 10 is 10."""
    walk_distance: float = WALK_DISTANCE
    """[m] a walk: a trial without a fall that travelled this far (the probe's and the exploitation's test)."""
    exploit: bool = True
    """Probe the mean after each generation and re-run it while it walks (module docstring)."""
    fall_cost: float = 2.0
    time_weight: float = 2.0
    max_distance: float = 5.0
    sigma_min: float = 1e-3
    shared_start: str = "generation"
    """Which samples share one start speed v0: "generation" (all of a generation's: its ranking is on one start)
    or "pair" (each mirrored pair)."""
    restart_sigma: float = 0.1
    """Restart the search from θ = 0 once σ falls below this (a converged search), unless the mean has walked
    SUCCESS_RUN times in a row; 0: never."""
    restart_generations: int = 40
    """Restart likewise after this many generations since the last start; 0: never."""
    exploit_samples: bool = True
    """Also exploit a walking sample: a generation's sample that walked (no fall, ≥ ``walk_distance``) is run again
    at once, from fresh starts, under the mean's rule (``exploit_rate``); its walk already counts towards the 10 in
    a row, so every walking θ the search finds is a try at the success run, not only the mean. Its re-runs do not
    enter the update; the generation then goes on (a generation that ended with it probes its new mean after)."""
    restart_from: str = "zero"
    """Where a restart starts: "zero" (θ = 0, the oscillator alone) or "best" (the mean that walked most often
    since it last moved, over the whole run, with σ_init and C = I again, probed at once; θ = 0 while no mean has
    walked): a stalled search keeps the walker it found instead of starting over."""
    exploit_rate: float = 0.8
    """0: the exploitation ends at the mean's first trial that does not walk. > 0: it goes on while the mean's walk
    rate since it last moved, (walks + 1) / (trials + 1 + ``exploit_prior``), is at least this (BO's rule): a mean
    that walks from most starts is run again after a fall instead of being searched away from."""
    exploit_prior: float = 0.25
    """Pseudo-count of failures in the walk rate (``exploit_rate``)."""
    walk_sigma_factor: float = 1.0
    """Multiply σ by this the first time the mean walks in a search (a probe or re-run that walked): the search
    turns local around a mean that walks, so its samples walk more often too; 1: unchanged."""
    stall_generations: int = 15
    """Restart likewise once this many generations have passed since the search's last walking trial (any trial:
    a sample, a probe or a re-run; counted from the search's start while none walked): a search that stopped
    finding walkers is abandoned early; 0: never (only ``restart_generations`` and ``restart_sigma``). 15 (150
    samples at λ = 10) was picked on used seeds over 0 and 20 (README); successful searches there went at most 11
    generations without a walk."""
    generation_start: str = "random"
    """Where a generation's shared start speed comes from: "random" (drawn, v0 ~ U(v0_range)) or "mean_failed"
    (the start of the mean's last trial that did not walk — the probe or the re-run that ended an exploitation —,
    so the generation ranks θ where the mean fails; drawn when there is none: the first generation, after a
    restart). Only with ``shared_start = "generation"``."""

    def __post_init__(self) -> None:
        rules = (("sigma_init", self.sigma_init > 0, "> 0"),
                 ("popsize", self.popsize >= 4 and self.popsize % 2 == 0, "an even number >= 4"),
                 ("walk_distance", self.walk_distance >= 0, ">= 0"), ("fall_cost", self.fall_cost >= 0, ">= 0"),
                 ("time_weight", self.time_weight >= 0, ">= 0"), ("max_distance", self.max_distance > 0, "> 0"),
                 ("sigma_min", 0 < self.sigma_min <= self.sigma_init, "in (0, sigma_init]"),
                 ("shared_start", self.shared_start in ("pair", "generation"), '"pair" or "generation"'),
                 ("restart_sigma", self.restart_sigma >= 0, ">= 0"),
                 ("restart_generations", self.restart_generations >= 0, ">= 0"),
                 ("restart_from", self.restart_from in ("zero", "best"), '"zero" or "best"'),
                 ("generation_start", self.generation_start in ("random", "mean_failed"),
                  '"random" or "mean_failed"'),
                 ("walk_sigma_factor", 0 < self.walk_sigma_factor <= 1, "in (0, 1]"),
                 ("stall_generations", self.stall_generations >= 0, ">= 0"),
                 ("exploit_rate", 0 <= self.exploit_rate <= 1, "in [0, 1]"),
                 ("exploit_prior", self.exploit_prior > 0, "> 0"))
        for key, ok, rule in rules:
            if not ok:
                raise ValueError(f"ES parameter {key} = {getattr(self, key)!r}: must be {rule}")


class ESLearner:
    """CMA-ES on a :class:`FeedbackWalker`; the same ``run``/``run_iter`` as :class:`PGPELearner`."""

    algorithm = "cmaes"

    def __init__(self, walker: FeedbackWalker, params: ESConfig | None = None, seed: int = 0,
                 success_distance: float = 0.0) -> None:
        self.walker = walker
        self.params = p = params or ESConfig()
        self.success_distance = success_distance_of(success_distance)
        self.rng = np.random.default_rng(seed)
        self.cma = CMAES(np.zeros(N_PARAMS), p.sigma_init, p.popsize, p.sigma_min)
        self._z: list[FloatArray] = []
        self._y: list[float] = []
        self._v0 = 0.0
        self._mean_runs = self._mean_walks = 0
        """The current mean's trials and walks since it last moved (``exploit_rate``)."""
        self._mean_walked = False
        """Whether the mean has walked in this search (``walk_sigma_factor``)."""
        self._failed_v0: float | None = None
        """The start speed of the mean's last trial that did not walk (``generation_start = "mean_failed"``)."""
        self._probe = False
        self._exploiting = False
        self._sample_theta: FloatArray | None = None
        """The walking sample under exploitation (``exploit_samples``); None: the exploited θ is the mean."""
        self._probe_after = False
        """Whether the mean is probed once the sample's exploitation ends (its generation had ended)."""
        self.exploited = 0
        """Trials outside the CMA update: the mean's probes and re-runs, and a walking sample's re-runs."""
        self.restarts = 0
        self._best_theta: FloatArray | None = None
        self._best_walks = 0
        """The mean that walked most often since it last moved (``restart_from = "best"``) and that count."""
        self._walks_in_a_row = 0
        self._longest_walk = 0
        self._sample_runs = self._sample_walks = 0
        self._last_walker: FloatArray | None = None
        """The θ of the last trial if it walked (:attr:`learned`)."""
        self._last_walk_generation = 0
        """The search's generation at its last walking trial (its start while none walked; ``stall_generations``)."""

    @property
    def mean(self) -> FloatArray:
        """The search's mean m: the learned feedback θ."""
        return self.cma.mean

    @property
    def learned(self) -> FloatArray:
        """The learned feedback θ: the θ of the last trial if it walked (after a success run: the θ that walked its
        last trial, with ``exploit_samples`` often a sample, not the mean), else the search's mean m."""
        return self.cma.mean if self._last_walker is None else self._last_walker

    @property
    def theta(self) -> FloatArray:
        """[θ (10), σ·sqrt(diag C) (10)]: the learned feedback (:attr:`learned`) and the exploration left (PGPE's
        layout)."""
        return np.concatenate([self.learned, self.cma.spread()])

    def objective(self, fell: bool, distance: float, steps: int) -> float:
        """The search's y of one trial of ``steps`` learning steps (module docstring)."""
        p, w = self.params, self.walker
        t_up = max(steps - w.penalty_steps, 0) * w.dt if fell else steps * w.dt
        return (p.time_weight * t_up / w.params.trial_seconds + float(np.clip(distance, -1.0, p.max_distance))
                - p.fall_cost * float(fell))

    def trial(self) -> tuple[float, bool, float, int]:
        """One trial: the mean (a probe or an exploitation re-run), a walking sample's re-run or the generation's
        next sample; remembers its θ if it walked (:attr:`learned`)."""
        ret, fell, dist, n = self._next_trial()
        walked = not fell and dist >= self.params.walk_distance
        self._last_walker = self.walker.theta.copy() if walked else None
        return ret, fell, dist, n

    def _walked_now(self) -> None:
        """Note that a trial of this search walked now (``stall_generations``)."""
        self._last_walk_generation = self.cma.generation

    def _next_trial(self) -> tuple[float, bool, float, int]:
        p, w = self.params, self.walker
        if self._sample_theta is not None:
            return self._sample_rerun()
        if self._probe or self._exploiting:
            w.set_feedback(self.cma.mean)
            v0 = float(self.rng.uniform(*w.params.v0_range))
            ret, fell, dist, n = _rollout(w, v0)
            self.exploited += 1
            if self._probe:
                self._mean_runs = self._mean_walks = 0
            self._probe = False
            walked = not fell and dist >= p.walk_distance
            if walked:
                self._walked_now()
            self._mean_runs += 1
            self._mean_walks += walked
            if self._mean_walks > self._best_walks:
                self._best_walks, self._best_theta = self._mean_walks, self.cma.mean.copy()
            self._exploiting = self._keeps_exploiting(walked, self._mean_walks, self._mean_runs)
            if not walked:
                self._failed_v0 = v0
            elif not self._mean_walked:
                self._mean_walked = True
                self.cma.sigma = max(p.sigma_min, self.cma.sigma * p.walk_sigma_factor)
            self._walks_in_a_row = self._walks_in_a_row + 1 if walked else 0
            self._longest_walk = max(self._longest_walk, self._walks_in_a_row)
            return ret, fell, dist, n
        k = len(self._y)
        if k % 2 == 0:  # a new mirrored pair: its direction, and its start speed (or the generation's)
            self._z.append(self.rng.standard_normal(N_PARAMS))
            if k == 0 and p.shared_start == "generation" and p.generation_start == "mean_failed" \
                    and self._failed_v0 is not None:
                self._v0 = self._failed_v0
            elif k == 0 or p.shared_start == "pair":
                self._v0 = float(self.rng.uniform(*w.params.v0_range))
        theta = self.cma.sample(self._z[-1] if k % 2 == 0 else -self._z[-1])
        w.set_feedback(theta)
        ret, fell, dist, n = _rollout(w, self._v0)
        self._y.append(self.objective(fell, dist, n))
        if not fell and dist >= p.walk_distance:
            self._walked_now()
        if len(self._y) == p.popsize:
            z = np.vstack([s * zk for zk in self._z for s in (1.0, -1.0)])
            self.cma.tell(z, np.asarray(self._y))
            self._z, self._y = [], []
            self._probe = p.exploit
            self._maybe_restart()
        if p.exploit_samples and not fell and dist >= p.walk_distance:
            self._sample_theta, self._probe_after, self._probe = theta, self._probe, False
            self._sample_runs = self._sample_walks = 1
        return ret, fell, dist, n

    def _sample_rerun(self) -> tuple[float, bool, float, int]:
        """One more trial of the walking sample under exploitation (``exploit_samples``), from a fresh start."""
        p, w = self.params, self.walker
        assert self._sample_theta is not None
        w.set_feedback(self._sample_theta)
        ret, fell, dist, n = _rollout(w, float(self.rng.uniform(*w.params.v0_range)))
        self.exploited += 1
        walked = not fell and dist >= p.walk_distance
        if walked:
            self._walked_now()
        self._sample_runs += 1
        self._sample_walks += walked
        if not self._keeps_exploiting(walked, self._sample_walks, self._sample_runs):
            self._sample_theta, self._probe = None, self._probe_after
        return ret, fell, dist, n

    def _keeps_exploiting(self, walked: bool, walks: int, runs: int) -> bool:
        """Whether a θ under exploitation (the mean, or a walking sample) runs again: it just walked, or its walk
        rate since it moved, (walks + 1) / (runs + 1 + ``exploit_prior``), holds ``exploit_rate``."""
        p = self.params
        return walked or (p.exploit_rate > 0 and (walks + 1.0) / (runs + 1.0 + p.exploit_prior) >= p.exploit_rate)

    def _maybe_restart(self) -> None:
        """A fresh search (σ_init, C = I) from θ = 0 or the best mean (``restart_from``) if it converged or ran too
        long without the mean walking SUCCESS_RUN times in a row (``restart_sigma``, ``restart_generations``)."""
        p, cma = self.params, self.cma
        if self._longest_walk >= SUCCESS_RUN:
            return
        stalled = 0 < p.stall_generations <= cma.generation - self._last_walk_generation
        if cma.sigma < p.restart_sigma or stalled or 0 < p.restart_generations <= cma.generation:
            from_best = p.restart_from == "best" and self._best_theta is not None
            start = self._best_theta if from_best and self._best_theta is not None else np.zeros(N_PARAMS)
            self.cma = CMAES(start, p.sigma_init, p.popsize, p.sigma_min)
            self._last_walk_generation = 0
            self.restarts += 1
            self._walks_in_a_row = self._longest_walk = 0
            self._failed_v0 = None
            self._mean_walked = False
            self._probe = from_best and p.exploit  # θ = 0 is the oscillator alone: no probe; a walker is probed

    def run(self, trials: int, stop_at_success: bool = False) -> LearningResult:
        return self.run_iter(range(trials), stop_at_success)

    def run_iter(self, trials: Iterable[int], stop_at_success: bool = False) -> LearningResult:
        """Run the trials of ``trials`` (fewer if ``stop_at_success``); ``theta`` is [learned θ, σ·sqrt(diag C)] at
        the end."""
        res = record_trials(self.trial, trials, stop_at_success, self.success_distance)
        res.theta = self.theta
        return res
