"""The covariance-matrix-adaptation evolution strategy (CMA-ES): the generation update.

Hansen (2016), "The CMA evolution strategy: a tutorial": default constants for dimension n and λ samples, weighted
recombination of the best μ = λ/2, cumulative step-size adaptation (the path p_σ), rank-one (p_c) and rank-μ
updates of C. The caller draws the generation's λ standard-normal directions z — for mirrored sampling (Brockhoff
et al. 2010) as pairs (z, −z) — and runs θ = m + σ B D z (:meth:`CMAES.sample`); :meth:`CMAES.tell` takes one
value per direction (maximised) and updates m, σ, C. No randomness of its own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class CMAES:
    """CMA-ES state for maximising a function of θ ∈ ℝⁿ from ``mean`` with step size ``sigma``."""

    def __init__(self, mean: FloatArray, sigma: float, popsize: int, sigma_min: float = 0.0) -> None:
        if popsize < 4 or popsize % 2 or not sigma > 0:
            raise ValueError(f"CMA-ES: need an even popsize >= 4 and sigma > 0, got {popsize}, {sigma}")
        self.n = n = mean.size
        self.mean, self.sigma, self.popsize, self.sigma_min = mean.astype(np.float64).copy(), sigma, popsize, sigma_min
        self.C = np.eye(n)
        self.B, self.D = np.eye(n), np.ones(n)
        self.p_sigma, self.p_c = np.zeros(n), np.zeros(n)
        mu = popsize // 2
        w = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
        self.weights = w / w.sum()
        self.mu_eff = me = float(1.0 / np.sum(self.weights ** 2))
        self.c_sigma = (me + 2) / (n + me + 5)
        self.d_sigma = 1 + 2 * max(0.0, np.sqrt((me - 1) / (n + 1)) - 1) + self.c_sigma
        self.c_c = (4 + me / n) / (n + 4 + 2 * me / n)
        self.c_1 = 2 / ((n + 1.3) ** 2 + me)
        self.c_mu = min(1 - self.c_1, 2 * (me - 2 + 1 / me) / ((n + 2) ** 2 + me))
        self.chi_n = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n ** 2))
        self.generation = 0

    def sample(self, z: FloatArray) -> FloatArray:
        """θ = m + σ B D z for one direction z."""
        out: FloatArray = self.mean + self.sigma * (self.B @ (self.D * z))
        return out

    def tell(self, z: FloatArray, values: FloatArray) -> None:
        """One generation's update from its λ directions z (λ, n) and their values (maximised)."""
        order = np.argsort(-np.asarray(values, dtype=np.float64), kind="stable")[: self.weights.size]
        zw = self.weights @ z[order]
        yw = self.B @ (self.D * zw)  # the step in θ / σ
        self.mean = self.mean + self.sigma * yw
        n, me = self.n, self.mu_eff
        self.p_sigma = (1 - self.c_sigma) * self.p_sigma + np.sqrt(self.c_sigma * (2 - self.c_sigma) * me) * (
            self.B @ zw)
        self.generation += 1
        norm_ps = float(np.linalg.norm(self.p_sigma))
        h_sigma = norm_ps / np.sqrt(1 - (1 - self.c_sigma) ** (2 * self.generation)) < (1.4 + 2 / (n + 1)) * self.chi_n
        self.p_c = (1 - self.c_c) * self.p_c + h_sigma * np.sqrt(self.c_c * (2 - self.c_c) * me) * yw
        ys = (self.B * self.D) @ z[order].T  # (n, μ): the selected steps in θ / σ
        self.C = ((1 - self.c_1 - self.c_mu) * self.C
                  + self.c_1 * (np.outer(self.p_c, self.p_c) + (1 - h_sigma) * self.c_c * (2 - self.c_c) * self.C)
                  + self.c_mu * (ys * self.weights) @ ys.T)
        self.sigma = max(self.sigma_min,
                         self.sigma * float(np.exp(self.c_sigma / self.d_sigma * (norm_ps / self.chi_n - 1))))
        self.C = 0.5 * (self.C + self.C.T)
        d2, self.B = np.linalg.eigh(self.C)
        self.D = np.sqrt(np.maximum(d2, 1e-20))

    def spread(self) -> FloatArray:
        """σ·sqrt(diag C): the current sampling standard deviation of each coordinate."""
        out: FloatArray = self.sigma * np.sqrt(np.diag(self.C))
        return out
