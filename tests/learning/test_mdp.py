"""Exact finite-MDP quantities against independent computations, and the PG/NPG/ARM-PG curves of Fig. 2.3 / A.1."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.learning.mdp import ExactGradients, FiniteMDP, three_state_problem
from pipeline.learning.policy import SoftmaxPolicy

REWARDS = [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 1.0)]  # ch. 2.4; Fig. A.1 cases 1 and 2


def _fd(f, theta, h=1e-6):
    return np.array([(f(theta + h * e) - f(theta - h * e)) / (2 * h) for e in np.eye(theta.size)])


def _random_problem(seed: int) -> ExactGradients:
    """4 states, 3 actions, action-dependent rewards, 5 shared parameters."""
    rng = np.random.default_rng(seed)
    p = rng.random((4, 3, 4)) + 0.05
    p /= p.sum(axis=2, keepdims=True)
    return ExactGradients(FiniteMDP(p, rng.normal(size=(4, 3))), SoftmaxPolicy(5), rng.normal(size=(4, 3, 5)))


@pytest.mark.parametrize("rewards", REWARDS)
def test_three_state_gradient_matches_finite_differences_of_eta(rewards):
    problem = three_state_problem(rewards)
    rng = np.random.default_rng(0)
    for theta in [np.zeros(4), *rng.normal(scale=2.0, size=(4, 4))]:
        np.testing.assert_allclose(problem.gradient(theta), _fd(problem.eta, theta), rtol=1e-6, atol=1e-9)


def test_gradient_with_action_rewards_matches_finite_differences():
    for seed in range(3):
        problem = _random_problem(seed)
        theta = np.random.default_rng(seed).normal(size=5)
        np.testing.assert_allclose(problem.gradient(theta), _fd(problem.eta, theta), rtol=1e-6, atol=1e-9)


def test_stationary_distribution_and_eta_against_a_long_simulation_and_power_iteration():
    problem = three_state_problem()
    theta = np.array([0.5, -1.0, 0.3, 0.2])
    pi = problem.probs(theta)
    d = problem.mdp.stationary(pi)
    power = np.linalg.matrix_power(problem.mdp.state_transitions(pi), 200)[0]
    np.testing.assert_allclose(d, power, atol=1e-12)
    states, _ = problem.mdp.sample_path(pi, 100_000, np.random.default_rng(1))
    np.testing.assert_allclose(np.bincount(states, minlength=3) / states.size, d, atol=0.01)
    assert problem.eta(theta) == pytest.approx(d[2])  # r = [0, 0, 1]


def test_fisher_matrix_equals_the_expected_negative_hessian_of_log_pi():
    problem = _random_problem(5)
    theta = np.random.default_rng(5).normal(size=5)
    d = problem.mdp.stationary(problem.probs(theta))
    pi = problem.probs(theta)
    hessian = np.zeros((5, 5))
    for s in range(4):
        for a in range(3):
            def g(t, s=s, a=a):
                return problem.policy.grad_log_prob(t, problem.psi[s], a)
            hessian -= d[s] * pi[s, a] * np.array([(g(theta + 1e-6 * e) - g(theta - 1e-6 * e)) / 2e-6
                                                    for e in np.eye(5)])
    np.testing.assert_allclose(problem.fisher(theta), hessian, rtol=1e-6, atol=1e-9)


def test_natural_and_arm_directions_solve_their_defining_systems():
    problem = three_state_problem((1.0, 0.0, 0.0))
    theta = np.array([0.2, -0.4, 0.1, 0.3])
    g, f = problem.gradient(theta), problem.fisher(theta)
    np.testing.assert_allclose((f + 1e-3 * np.eye(4)) @ problem.natural_gradient(theta, reg=1e-3), g, atol=1e-12)
    np.testing.assert_allclose(problem.natural_gradient(theta, reg=0.0), np.linalg.lstsq(f, g, rcond=1e-10)[0],
                               atol=1e-9)  # F is singular here (φ₃ = φ₁, φ₄ = φ₂): minimum-norm solution
    for eps in (0.0, 1e-3):  # eq. A.6 and eq. A.2 with Ĝ = ∇η∇ηᵀ + εI
        arm = problem.arm_direction(theta, reg=eps)
        assert g @ arm == pytest.approx(g @ g / (g @ g + eps))
        if eps:
            np.testing.assert_allclose(arm, np.linalg.solve(np.outer(g, g) + eps * np.eye(4), g), rtol=1e-9)


def _iterations_to(etas: np.ndarray, level: float) -> int:
    hit = np.flatnonzero(etas >= level)
    return int(hit[0]) if hit.size else etas.size


@pytest.mark.parametrize("rewards", [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)])
def test_npg_and_arm_reach_the_optimum_far_faster_than_pg(rewards):
    """Fig. 2.3 / A.1: step sizes set so that every method starts with the same slope dη/dk (ARM-PG: α = 0.005)."""
    problem = three_state_problem(rewards)
    theta0 = np.zeros(4)
    optimum = problem.optimum()
    g0 = problem.gradient(theta0)
    iters = {}
    for method in ("pg", "npg", "arm"):
        alpha = 0.005 / (g0 @ problem.direction(method, theta0))
        etas, _ = problem.ascend(method, theta0, alpha, 1500)
        assert etas[1] - etas[0] == pytest.approx(0.005, rel=0.1)  # the same initial slope
        assert np.all(np.diff(etas) > -1e-12)  # monotone ascent
        iters[method] = {lvl: _iterations_to(etas, lvl * optimum) for lvl in (0.95, 0.99)}
    # the dissertation's order near the optimum: ARM-PG first, then NPG, PG far behind (measured at 99 %:
    # 33 / 79 / 692 iterations for rewards (1, 0, 0) and 96 / 101 / 404 for (0, 0, 1))
    assert iters["arm"][0.99] <= iters["npg"][0.99] < iters["pg"][0.99], iters
    for method in ("npg", "arm"):
        assert iters[method][0.99] < 0.3 * iters["pg"][0.99], iters
        assert iters[method][0.95] < iters["pg"][0.95], iters
    if rewards == (1.0, 0.0, 0.0):  # Fig. A.1 case 1: already at 95 % the gap is large
        assert iters["npg"][0.95] < 0.5 * iters["pg"][0.95] and iters["arm"][0.95] < 0.3 * iters["pg"][0.95], iters


def test_mdp_errors():
    with pytest.raises(InputError, match=r"each p\(·\|s, a\) must sum to 1; \(s=0, a=1\) sums to 0.5"):
        FiniteMDP([[[1.0, 0.0], [0.5, 0.0]], [[0.0, 1.0], [0.0, 1.0]]], [0.0, 1.0])
    with pytest.raises(InputError, match=r"rewards: expected \(2,\) or \(2, 2\)"):
        FiniteMDP([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]], [0.0, 1.0, 2.0])
    absorbing = FiniteMDP([[[1.0, 0.0]], [[0.0, 1.0]]], [0.0, 1.0])  # two closed classes
    with pytest.raises(InputError, match="no unique stationary distribution"):
        absorbing.stationary([[1.0], [1.0]])
    with pytest.raises(ConfigError, match="unknown method 'newton'; choose one of 'pg', 'npg', 'arm'"):
        three_state_problem().direction("newton", np.zeros(4))
