"""PG vs NPG vs ARM-PG on the 3-state MDP: exact gradients (Fig. 2.3 / A.1) and sampled cases A, B, C (Fig. A.2).

Step sizes follow the dissertation: "tuned so that the initial slope of the average reward is close" — here set
exactly, α_m = slope / (∇ηᵀ d_m(θ₀)) for each method's direction d_m at θ₀ = 0, so every method starts with
dη/dk = ``slope``. Ratios are against vanilla PG measured in the same run. Also: how fast GPOMDP's estimate
approaches the exact gradient, and the NGnet readout speed (9216 bases) that the CPG learner relies on.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from benchmarks._timing import best_of
from pipeline.learning import NGnet, gpomdp, sampled_ascent, three_state_problem
from pipeline.learning.mdp import ExactGradients

METHODS = ("pg", "npg", "arm")
REWARDS = {"ch2.4 r=[0,0,1]": (0.0, 0.0, 1.0), "A.1(1) r=[1,0,0]": (1.0, 0.0, 0.0), "A.1(2) r=[0,1,1]": (0.0, 1.0, 1.0)}


def _first(etas: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(etas >= level)
    return int(hit[0]) if hit.size else None


def _alphas(problem: ExactGradients, theta0: np.ndarray, slope: float) -> dict[str, float]:
    g0 = problem.gradient(theta0)
    return {m: slope / float(g0 @ problem.direction(m, theta0)) for m in METHODS}


def _ratio(a: int | None, b: int | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def exact_rows(slope: float = 0.005, iterations: int = 4000) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    theta0 = np.zeros(4)
    for name, rewards in REWARDS.items():
        problem = three_state_problem(rewards)
        optimum = problem.optimum()
        alphas = _alphas(problem, theta0, slope)
        hits: dict[str, dict[float, int | None]] = {}
        for method in METHODS:
            etas, _ = problem.ascend(method, theta0, alphas[method], iterations)
            hits[method] = {lvl: _first(etas, lvl * optimum) for lvl in (0.9, 0.95, 0.99, 0.999)}
            rows.append({"benchmark": "three_state_exact", "rewards": name, "method": method,
                         "alpha": alphas[method], "eta0": etas[0], "eta_optimum": optimum,
                         "eta_final": etas[-1], "iterations": iterations,
                         **{f"iters_to_{lvl:g}_opt": hits[method][lvl] for lvl in (0.9, 0.95, 0.99, 0.999)}})
        for method in ("npg", "arm"):
            rows.append({"benchmark": "three_state_exact", "rewards": name, "ratio_vs": "pg (baseline)",
                         "method": method,
                         **{f"ratio_iters_to_{lvl:g}_opt": _ratio(hits[method][lvl], hits["pg"][lvl])
                            for lvl in (0.95, 0.99)}})
    # the step sizes printed under Fig. 2.3 (PG 0.1, NPG 0.003), for comparison with the calibrated ones
    problem = three_state_problem((0.0, 0.0, 1.0))
    slopes: dict[str, float] = {}
    for method, alpha in (("pg", 0.1), ("npg", 0.003)):
        etas, _ = problem.ascend(method, theta0, alpha, iterations)
        slopes[method] = float(etas[1] - etas[0])
        rows.append({"benchmark": "three_state_exact_fig2.3_alphas", "rewards": "ch2.4 r=[0,0,1]", "method": method,
                     "alpha": alpha, "initial_slope": etas[1] - etas[0], "eta_final": etas[-1],
                     "iters_to_0.95_opt": _first(etas, 0.95 * problem.optimum())})
    rows.append({"benchmark": "three_state_exact_fig2.3_alphas", "rewards": "ch2.4 r=[0,0,1]",
                 "initial_slope_ratio_npg_over_pg": slopes["npg"] / slopes["pg"],
                 "note": "the dissertation tuned these step sizes for close initial slopes"})
    return rows


def sampled_rows(runs: int = 10, slope: float = 0.01) -> list[dict[str, Any]]:
    """Fig. A.2: β = 0.9, averaged over ``runs`` seeds; A: 5000 samples per estimate, B: 50, C: 50 + baseline."""
    cases = {"A": (5000, "none", 60), "B": (50, "none", 100), "C": (50, "average", 100)}
    rows: list[dict[str, Any]] = []
    theta0 = np.zeros(4)
    for name in ("A.1(1) r=[1,0,0]", "A.1(2) r=[0,1,1]"):
        problem = three_state_problem(REWARDS[name])
        optimum = problem.optimum()
        alphas = _alphas(problem, theta0, slope)
        for case, (samples, baseline, iterations) in cases.items():
            t0 = time.perf_counter()
            variants = [(m, 0.0) for m in METHODS] + [("arm", 1e-4)]
            means: dict[str, np.ndarray] = {}
            for method, arm_reg in variants:
                curves = [sampled_ascent(problem, method, theta0, alphas[method], iterations, samples, beta=0.9,
                                         rng=seed, baseline=baseline, arm_reg=arm_reg)[0] for seed in range(runs)]
                label = method if arm_reg == 0 else f"arm (eps={arm_reg:g})"
                mean = np.mean(curves, axis=0)
                means[label] = mean
                rows.append({"benchmark": "three_state_sampled", "case": case, "rewards": name, "method": label,
                             "samples_per_estimate": samples, "baseline": baseline, "runs": runs,
                             "eta0": mean[0], "eta_optimum": optimum,
                             **{f"eta_at_{k}": float(mean[k]) for k in (10, 20, 50) if k <= iterations},
                             "eta_final": float(mean[-1]), "iters_to_0.95_opt": _first(mean, 0.95 * optimum)})
            for label in ("npg", "arm", "arm (eps=0.0001)"):
                rows.append({"benchmark": "three_state_sampled", "case": case, "rewards": name, "method": label,
                             "ratio_vs": "pg (baseline)",
                             "ratio_iters_to_0.95_opt": _ratio(_first(means[label], 0.95 * optimum),
                                                               _first(means["pg"], 0.95 * optimum)),
                             "ratio_gap_at_20": float((optimum - means[label][20]) / (optimum - means["pg"][20]))})
            rows.append({"benchmark": "three_state_sampled", "case": case, "rewards": name,
                         "seconds_all_methods": time.perf_counter() - t0})
    return rows


def gpomdp_rows() -> list[dict[str, Any]]:
    problem = three_state_problem((0.0, 0.0, 1.0))
    theta = np.array([0.5, -1.0, 0.2, 0.3])
    exact = problem.gradient(theta)
    rows: list[dict[str, Any]] = []
    for steps in (1_000, 10_000, 100_000):
        states, actions = problem.mdp.sample_path(problem.probs(theta), steps, np.random.default_rng(0))
        scores = problem.policy.scores(theta, problem.psi)[states[:-1], actions]
        est = gpomdp(scores, problem.mdp.rewards[states[1:], 0], beta=0.9)
        rows.append({"benchmark": "gpomdp_vs_exact", "samples": steps, "beta": 0.9,
                     "cosine": float(est @ exact / np.linalg.norm(est) / np.linalg.norm(exact)),
                     "norm_ratio": float(np.linalg.norm(est) / np.linalg.norm(exact))})
    return rows


def ngnet_rows() -> list[dict[str, Any]]:
    pi = np.pi
    net = NGnet([-pi / 3, -3 * pi, -pi / 3, -3 * pi], [pi / 3, 3 * pi, pi / 3, 3 * pi], [12, 8, 12, 8])
    rng = np.random.default_rng(0)
    weights = rng.normal(size=(net.n_features, 4))
    x = rng.uniform(net.lows, net.highs)
    fast = best_of(lambda: net.predict(weights, x), number=2000)
    dense = best_of(lambda: net(x), number=2000)
    brute = best_of(lambda: net.brute_force(x) @ weights, number=200)
    return [
        {"benchmark": "ngnet_readout", "bases": net.n_features, "outputs": 4, "impl": "separable (predict)",
         "us_per_call": fast * 1e6},
        {"benchmark": "ngnet_readout", "bases": net.n_features, "impl": "separable dense b(x)",
         "us_per_call": dense * 1e6},
        {"benchmark": "ngnet_readout", "bases": net.n_features, "outputs": 4, "impl": "brute force (baseline)",
         "us_per_call": brute * 1e6},
        {"benchmark": "ngnet_readout", "ratio_brute_over_separable": brute / fast},
    ]


def run() -> list[dict[str, Any]]:
    return exact_rows() + sampled_rows() + gpomdp_rows() + ngnet_rows()
