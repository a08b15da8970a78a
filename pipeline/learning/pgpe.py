"""Parameter-exploring policy gradients with symmetric sampling (PGPE; Sehnke et al. 2010, Neural Networks 23(4)).

A policy gradient in the space of the parameters of a deterministic controller ``a = μ(x; θ)``: θ is drawn per
episode from ``N(m, diag s²)`` and the gradient of the expected return ``J(m, s)`` is estimated from pairs of
episodes with ``θ = m ± ε``, ``ε ~ N(0, diag s²)``::

    m ← m + α_m ε (R⁺ − R⁻) / (2 c)
    s ← s + α_s ((R⁺ + R⁻)/2 − b) / c · (ε² − s²) / s                (sigma_update = "additive", the default)
    log s ← log s + α_s ((R⁺ + R⁻)/2 − b) / c · (ε²/s² − 1)          (sigma_update = "log")

with ``b`` the mean and ``c`` the standard deviation (at least ``min_scale``) of the last ``window`` returns.
The two std rules agree to first order in α_s. The additive one is unbiased in s but not in log s: with one pair
per update its noise alone (returns that carry no information about ε) makes log s drift by about −α_s² r² per
update (Jensen; r the normalised pair return above), so on a 100-parameter policy the median std halves within
1000 episodes with no evidence behind it, and the mean's expected step, which scales as s², shrinks with it. The
log rule (the exponential parametrisation of separable NES, Schaul et al. 2011) makes log s a martingale under
such noise: s then shrinks or grows only where the returns correlate with ε². This class defaults to the
published (additive) rule; the punch learner uses the log rule from its version 0.5, under which every fresh seed
of its study reached the target within 3000 episodes and the additive rule's did not (docs/punch.md).
The pair difference is a central finite difference of J along ε, so the per-step noise of a Gaussian action
policy (eq. 4.25) is replaced by one perturbation per episode: the estimate's variance does not grow with the
number of learning steps. The caller runs the episodes; :class:`PGPE` only proposes and updates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import ConfigError
from pipeline.learning._checks import finite_array, positive

Vec = NDArray[np.float64]


class PGPE:
    """Symmetric-sampling PGPE over ``n`` parameters (module docstring).

    Args:
        n: number of policy parameters.
        sigma: initial exploration std s₀ (a number or one per parameter).
        alpha_mean: step size α_m of the mean.
        alpha_sigma: step size α_s of the exploration std (0 keeps it fixed).
        sigma_bounds: s stays within (low, high) × s₀.
        window: returns used for the baseline b and the scale c.
        min_scale: lower bound of c (stops a run of equal returns from blowing up the step).
        mean, std: start values (zeros and s₀ by default), e.g. to resume.
        sigma_update: ``"additive"`` (default, Sehnke et al.) or ``"log"``, the std rule (module docstring).
    """

    def __init__(self, n: int, sigma: float | ArrayLike, alpha_mean: float, alpha_sigma: float = 0.0,
                 sigma_bounds: tuple[float, float] = (0.2, 2.0), window: int = 40, min_scale: float = 1.0,
                 mean: ArrayLike | None = None, std: ArrayLike | None = None,
                 sigma_update: Literal["log", "additive"] = "additive") -> None:
        self.n = int(n)
        s0 = np.broadcast_to(np.asarray(sigma, dtype=float), (self.n,)).copy()
        if not np.all(s0 > 0):
            positive("sigma", float(s0.min()))
        self.sigma0 = finite_array("sigma", s0, (self.n,))
        self.alpha_mean = positive("alpha_mean", alpha_mean)
        self.alpha_sigma = positive("alpha_sigma", alpha_sigma, allow_zero=True)
        lo, hi = (positive("sigma_bounds[0]", sigma_bounds[0]), positive("sigma_bounds[1]", sigma_bounds[1]))
        self.bounds = (min(lo, hi), max(lo, hi))
        self.window = int(positive("window", window))
        self.min_scale = positive("min_scale", min_scale)
        self.mean = np.zeros(self.n) if mean is None else finite_array("mean", mean, (self.n,)).copy()
        self.std = self.sigma0.copy() if std is None else finite_array("std", std, (self.n,)).copy()
        if sigma_update not in ("log", "additive"):
            raise ConfigError(f"sigma_update must be 'log' or 'additive', got {sigma_update!r}",
                              name="sigma_update", value=sigma_update)
        self.sigma_update = sigma_update

    def sample(self, rng: np.random.Generator) -> Vec:
        """A perturbation ε (n,) ~ N(0, diag s²); run ``mean + ε`` and ``mean − ε``."""
        return np.asarray(rng.normal(0.0, self.std), dtype=float)

    def baseline_and_scale(self, returns: Sequence[float]) -> tuple[float, float]:
        """(b, c) from the last ``window`` of ``returns`` (all returns so far, the newest pair included)."""
        recent = np.asarray(returns[-self.window:], dtype=float)
        if recent.size == 0:
            return 0.0, self.min_scale
        return float(recent.mean()), max(float(recent.std()), self.min_scale)

    def update(self, eps: ArrayLike, r_plus: float, r_minus: float, returns: Sequence[float]) -> Vec:
        """Update the mean and std from the pair's returns; ``returns`` is the history for b and c (the pair
        included). Returns the mean's step."""
        e = finite_array("eps", eps, (self.n,))
        b, c = self.baseline_and_scale(returns)
        step = self.alpha_mean * e * (float(r_plus) - float(r_minus)) / (2.0 * c)
        self.mean = self.mean + step
        if self.alpha_sigma > 0:
            r = ((float(r_plus) + float(r_minus)) / 2.0 - b) / c
            if self.sigma_update == "log":
                std = self.std * np.exp(self.alpha_sigma * r * (e**2 / self.std**2 - 1.0))
            else:
                std = self.std + self.alpha_sigma * r * (e**2 - self.std**2) / self.std
            self.std = np.clip(std, self.bounds[0] * self.sigma0, self.bounds[1] * self.sigma0)
        return np.asarray(step)
