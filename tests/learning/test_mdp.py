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


def _equal_slope_runs(rewards: tuple[float, float, float], iterations: int = 1500) -> dict[str, np.ndarray]:
    """Fig. 2.3 / A.1: step sizes set so that every method starts with the same slope dη/dk = 0.005."""
    problem = three_state_problem(rewards)
    theta0 = np.zeros(4)
    g0 = problem.gradient(theta0)
    runs = {}
    for method in ("pg", "npg", "arm"):
        alpha = 0.005 / (g0 @ problem.direction(method, theta0))
        etas, _ = problem.ascend(method, theta0, alpha, iterations)
        assert etas[1] - etas[0] == pytest.approx(0.005, rel=0.1)  # the same initial slope
        if method == "arm":  # its step α/‖∇η‖ grows near the optimum: η overshoots and dips (by < 0.005 here)
            assert np.diff(etas).min() > -0.005
        else:
            assert np.all(np.diff(etas) > -1e-12)  # monotone ascent
        runs[method] = etas
    return runs


def test_fig_2_3_step_sizes_give_close_initial_slopes_under_libpg_table():
    """Fig. 2.3: "α = 0.1 and α = 0.003 ... tuned so that the initial slope of the average reward is close"."""
    problem = three_state_problem((0.0, 0.0, 1.0))
    slopes = {}
    for method, alpha in (("pg", 0.1), ("npg", 0.003)):
        etas, _ = problem.ascend(method, np.zeros(4), alpha, 1)
        slopes[method] = etas[1] - etas[0]
    assert 0.9 < slopes["npg"] / slopes["pg"] < 1.0  # 0.95 (the made-up table used before gave 0.53)
    assert problem.eta(np.zeros(4)) == pytest.approx(1 / 6)
    assert problem.optimum() == pytest.approx(0.35556, abs=1e-5)


@pytest.mark.parametrize("rewards", [(0.0, 0.0, 1.0), (0.0, 1.0, 1.0)])
def test_arm_pg_then_npg_reach_the_optimum_far_before_pg(rewards):
    """Sec. 2.4 (r = [0, 0, 1]) and Fig. A.1 case 2 (r = [0, 1, 1]): ARM-PG is fastest near the optimum.

    Measured (iterations to 95 % / 99 % of the optimum): r = [0, 0, 1] ARM 41/58, NPG 116/162, PG 1163/—;
    r = [0, 1, 1] ARM 54/72, NPG 115/161, PG 1553/— (PG has not reached 99 % after 4000 iterations)."""
    optimum = three_state_problem(rewards).optimum()
    runs = _equal_slope_runs(rewards)
    iters = {m: {lvl: _iterations_to(e, lvl * optimum) for lvl in (0.95, 0.99)} for m, e in runs.items()}
    for lvl in (0.95, 0.99):
        assert iters["arm"][lvl] < iters["npg"][lvl] < iters["pg"][lvl], iters
        assert iters["npg"][lvl] < 0.2 * iters["pg"][lvl], iters
    assert runs["arm"][-1] == pytest.approx(optimum, abs=1e-4) and runs["npg"][-1] == pytest.approx(optimum, abs=1e-4)


def test_with_reward_on_a_pg_and_arm_pg_settle_on_a_sub_optimum_that_npg_escapes():
    """Fig. A.1 case 1 (r = [1, 0, 0]) under libPG's table: the gradient flow (PG, and ARM-PG, which only rescales
    the gradient) runs to "always a₂" (η → 0.7, a local optimum at infinity), NPG to the optimum 0.8
    (a₂ in A and C, a₁ in B). ARM-PG still gets to its own limit fastest (99 %: ARM 42, NPG 173, PG 893)."""
    problem = three_state_problem((1.0, 0.0, 0.0))
    assert problem.optimum() == pytest.approx(0.8)
    runs = _equal_slope_runs((1.0, 0.0, 0.0), iterations=4000)
    assert runs["npg"][-1] == pytest.approx(0.8, abs=1e-4)
    assert runs["arm"][-1] == pytest.approx(0.7, abs=1e-4) and runs["pg"][-1] == pytest.approx(0.7, abs=2e-3)

    def to_own_limit(etas: np.ndarray) -> int:
        return _iterations_to(etas, etas[0] + 0.99 * (etas[-1] - etas[0]))

    assert to_own_limit(runs["arm"]) < to_own_limit(runs["npg"]) < to_own_limit(runs["pg"])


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
