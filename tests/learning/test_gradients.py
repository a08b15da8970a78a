"""Sampled estimators against exact quantities on the 3-state MDP; Algorithm 1 cases A, B, C in smoke form."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.learning.gradients import (
    OnlineGPOMDP,
    arm_direction,
    discounted_trace,
    fisher_estimate,
    gpomdp,
    natural_direction,
    sampled_ascent,
)
from pipeline.learning.mdp import three_state_problem


def _path(problem, theta, steps, seed):
    states, actions = problem.mdp.sample_path(problem.probs(theta), steps, np.random.default_rng(seed))
    scores = problem.policy.scores(theta, problem.psi)[states[:-1], actions]
    return scores, problem.mdp.rewards[states[1:], 0]


def test_discounted_trace_equals_the_recursion():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(1000, 3))
    for beta in (0.0, 0.5, 0.9):
        z, ref = np.zeros(3), []
        for row in x:
            z = beta * z + row
            ref.append(z.copy())
        np.testing.assert_allclose(discounted_trace(x, beta), np.array(ref), atol=1e-12)


def test_online_algorithm_1_equals_the_vectorised_estimate():
    rng = np.random.default_rng(1)
    scores, rewards = rng.normal(size=(500, 4)), rng.normal(size=500)
    online = OnlineGPOMDP(4, beta=0.9)
    for s, r in zip(scores, rewards, strict=True):
        online.update(s, r, baseline=0.25)
    np.testing.assert_allclose(online.g, gpomdp(scores, rewards, 0.9, baseline=0.25), atol=1e-12)
    online.reset()
    assert online.t == 0 and not online.g.any()


@pytest.mark.parametrize("rewards", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)])
def test_gpomdp_converges_to_the_exact_gradient(rewards):
    problem = three_state_problem(rewards)
    for theta in (np.zeros(4), np.array([0.5, -1.0, 0.2, 0.3])):
        exact = problem.gradient(theta)
        scores, r = _path(problem, theta, 100_000, seed=0)
        est = gpomdp(scores, r, beta=0.9)
        cosine = est @ exact / np.linalg.norm(est) / np.linalg.norm(exact)
        assert cosine > 0.9, cosine
        assert np.linalg.norm(est) == pytest.approx(np.linalg.norm(exact), rel=0.25)
        np.testing.assert_allclose(fisher_estimate(scores), problem.fisher(theta), atol=2e-3)


def test_direction_helpers():
    g = np.array([3.0, 4.0])
    assert arm_direction(g) @ g == pytest.approx(1.0)  # Δη ≈ α per step (eq. A.6)
    assert not arm_direction(np.zeros(2)).any()
    f = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(natural_direction(g, f, reg=1e-9), np.linalg.solve(f, g), rtol=1e-6)


CASES = {"A": (2000, "none"), "B": (50, "none"), "C": (50, "average")}  # Fig. A.2: many / few samples, baseline


@pytest.fixture(scope="module")
def fig_a2_smoke() -> dict[str, dict[str, np.ndarray]]:
    """Mean η curves over 3 seeds, 30 iterations, β = 0.9, r = [0, 1, 1] (Fig. A.2 (2)), equal initial slopes."""
    problem = three_state_problem((0.0, 1.0, 1.0))
    theta0 = np.zeros(4)
    g0 = problem.gradient(theta0)
    curves: dict[str, dict[str, np.ndarray]] = {}
    for case, (samples, baseline) in CASES.items():
        curves[case] = {}
        for method in ("pg", "npg", "arm"):
            alpha = 0.01 / (g0 @ problem.direction(method, theta0))  # the same initial slope, as in App. A
            runs = [sampled_ascent(problem, method, theta0, alpha, 30, samples, beta=0.9, rng=seed,
                                   baseline=baseline)[0] for seed in range(3)]
            curves[case][method] = np.mean(runs, axis=0)
    return curves


@pytest.mark.parametrize("case", sorted(CASES))
def test_sampled_cases_of_fig_a2_smoke(fig_a2_smoke, case):
    curves = fig_a2_smoke[case]
    eta0 = curves["pg"][0]
    assert all(c.shape == (31,) and np.all(np.isfinite(c)) and c[0] == eta0 for c in curves.values())
    assert curves["npg"][-1] > eta0 + 0.1, curves  # NPG learns in every case (0.67, 0.74, 0.64 at 30)
    if case != "B":  # enough samples, or a baseline: every method improves (min 0.58 at 30)
        assert min(c[-1] for c in curves.values()) > eta0 + 0.05, curves


def test_arm_pg_deteriorates_with_few_samples_and_recovers_with_a_baseline(fig_a2_smoke):
    """App. A.5: case B hurts ARM-PG most (0.52 at 30 vs PG 0.56, NPG 0.74); the average-reward baseline
    (case C) repairs it (0.61). Under libPG's table NPG, not ARM-PG, is best in cases A and C (see docs)."""
    arm_b, arm_c = fig_a2_smoke["B"]["arm"][-1], fig_a2_smoke["C"]["arm"][-1]
    assert arm_c > arm_b + 0.05
    assert arm_b < fig_a2_smoke["B"]["pg"][-1] and arm_b < fig_a2_smoke["B"]["npg"][-1]


def test_sampled_ascent_is_deterministic_under_a_seed():
    problem = three_state_problem()
    run = [sampled_ascent(problem, "npg", np.zeros(4), 0.05, 5, 200, 0.9, rng=seed)[1] for seed in (11, 11, 12)]
    np.testing.assert_array_equal(run[0], run[1])
    assert not np.array_equal(run[0], run[2])


def test_gradient_errors():
    problem = three_state_problem()
    with pytest.raises(ConfigError, match="unknown method 'sgd'; choose one of pg, npg, arm"):
        sampled_ascent(problem, "sgd", np.zeros(4), 0.1, 1, 10, 0.9, rng=0)
    with pytest.raises(ConfigError, match="unknown baseline 'optimal'"):
        sampled_ascent(problem, "pg", np.zeros(4), 0.1, 1, 10, 0.9, rng=0, baseline="optimal")
    with pytest.raises(ConfigError, match=r"rng must be a numpy\.random\.Generator or an integer seed"):
        sampled_ascent(problem, "pg", np.zeros(4), 0.1, 1, 10, 0.9, rng=None)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"beta must lie in \[0, 1\), got 1.5"):
        gpomdp(np.zeros((3, 2)), np.zeros(3), beta=1.5)
    with pytest.raises(InputError, match=r"rewards: expected shape \(3\), got \(2,\)"):
        gpomdp(np.zeros((3, 2)), np.zeros(2), beta=0.5)
