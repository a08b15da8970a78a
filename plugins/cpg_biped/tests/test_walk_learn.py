"""The controller takes steps, learning runs deterministically, the fast learner equals the library's."""

from __future__ import annotations

import importlib.metadata as md

import numpy as np
import pytest
from synergy_cpg_biped.fast import FastActorCritic
from synergy_cpg_biped.learning import SUCCESS_RUN, CPGLearner, LearningConfig, LearningResult, hip_ngnet
from synergy_cpg_biped.plugin import CPGBipedConfig, CPGBipedLearner
from synergy_cpg_biped.walker import Walker, WalkerParams

from pipeline.errors import ConfigError
from pipeline.learning import ContinuousActorCritic, ContinuousTDCritic, GaussianPolicy
from pipeline.stages import StageContext
from pipeline.testing import check_plugin_class


def test_without_feedback_the_robot_steps_then_falls() -> None:
    # Fig. 3.6(1) / 3.7: before learning (zero feedback) the robot takes a few steps and falls over
    w = Walker(WalkerParams(trial_seconds=6.0))
    w.reset(v0=0.12)
    done = False
    while not done:
        _, _, done = w.advance(np.zeros(4))
    legs = [leg for _, leg, _ in w.touchdown_log]
    assert w.fell and 0.8 < w.time < 4.0
    assert 0 in legs and 1 in legs and len(legs) >= 2


def test_fast_actor_critic_matches_library() -> None:
    net = hip_ngnet()
    k, dt = net.n_features, 0.01
    policy = GaussianPolicy(k, n_actions=4)
    lib = ContinuousActorCritic(policy, ContinuousTDCritic(k, 50.0, 1.0, 0.1, dt),
                                rates=policy.blockwise(20.0, 10.0), kappa=policy.blockwise(1.0, 1.0))
    fast = FastActorCritic(k, 4, dt, 1.0, 50.0, 0.1, 20.0, 10.0, 1.0, 1.0)
    r1, r2, rs = np.random.default_rng(3), np.random.default_rng(3), np.random.default_rng(4)
    x = np.zeros(4)
    for i in range(60):
        x_next = x + 0.1 * rs.standard_normal(4)
        b, b2 = net(x), net(x_next)
        a1, a2 = np.asarray(lib.act(b, r1)), fast.act(b, r2)
        np.testing.assert_allclose(a1, a2, rtol=1e-9, atol=1e-12)
        r = float(rs.uniform(-1, 1))
        d1, d2 = lib.step(b, a1, r, b2, i == 59), fast.step(b, a2, r, b2, i == 59)
        assert d1 == pytest.approx(d2, rel=1e-9, abs=1e-12)
        x = x_next
    np.testing.assert_allclose(lib.theta, fast.theta, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(lib.critic.weights, fast.wc, rtol=1e-8, atol=1e-12)


def test_a_bounded_sigma_and_its_trace_term_match_a_numerical_log_likelihood_gradient() -> None:
    """σ = σ_max / (1 + e^(−w)): the σ trace gains Δt · ∂ln π(a)/∂w, checked by central differences of ln N."""
    k, dt, sigma_max = 5, 0.02, 0.35
    fast = FastActorCritic(k, 4, dt, 1.0, 50.0, 0.1, 20.0, 10.0, 1.0, 1.0, sigma_max=sigma_max)
    fast.ws[:] = [-1.0, 0.0, 1.0, 2.0]
    b = np.random.default_rng(0).uniform(0, 1, k)
    a = b @ fast.W + np.array([0.1, -0.3, 0.05, 0.4])
    sigma = fast.sigma()
    assert np.all(sigma < sigma_max) and sigma[1] == pytest.approx(sigma_max / 2)

    def log_pi(w: np.ndarray) -> np.ndarray:
        s = sigma_max / (1.0 + np.exp(-w))
        return -0.5 * ((a - b @ fast.W) / s) ** 2 - np.log(s)

    h = 1e-6
    numeric = (log_pi(fast.ws + h) - log_pi(fast.ws - h)) / (2 * h)
    fast.beta_sigma = 0.0  # keep w fixed so that only the trace moves
    fast.step(b, a, 0.0, b, False)
    np.testing.assert_allclose(fast.es, dt * numeric, rtol=1e-6)
    with pytest.raises(ValueError, match="sigma_max"):
        CPGLearner(Walker(WalkerParams()), params=LearningConfig(sigma_max=0.5), fast=False)


@pytest.mark.parametrize("algorithm", ["actor_critic", "value_function"])
def test_smoke_learning_is_deterministic(algorithm: str) -> None:
    def run() -> list[float]:
        learner = CPGLearner(Walker(WalkerParams(trial_seconds=2.0)), algorithm, seed=7)
        return learner.run(4).returns

    first, second = run(), run()
    assert first == second
    assert len(first) == 4 and all(np.isfinite(first))


def test_the_actor_learns_through_its_rate_and_the_critic_learns_either_way() -> None:
    """Holds for any seed (no count of a chaotic walk): with β^μ = 0 the policy mean stays exactly at its zero
    start while the critic's weights move; with β^μ = 60 the mean moves too. σ (β^σ = 0) never moves."""
    k = hip_ngnet().n_features

    def learn(beta_mu: float, seed: int) -> CPGLearner:
        learner = CPGLearner(Walker(WalkerParams(trial_seconds=1.0, learn_dt=0.05)),
                             params=LearningConfig(beta_mu=beta_mu), seed=seed)
        learner.run(3)
        return learner

    for seed in (0, 11):
        frozen, moving = learn(0.0, seed), learn(60.0, seed)
        assert not frozen.theta[: k * 4].any() and np.abs(frozen.critic_weights).max() > 0
        assert np.abs(moving.theta[: k * 4]).max() > 0 and np.all(np.isfinite(moving.theta))
        for learner in (frozen, moving):
            assert np.array_equal(learner.theta[k * 4:], np.full(4, LearningConfig().ws_init))


def test_plugin_class_and_learn(tmp_path: object) -> None:
    check_plugin_class(CPGBipedLearner)
    cfg = CPGBipedConfig(trials=3, trial_seconds=1.0, algorithm="actor_critic")
    ctx = StageContext(robot_name="cpg_biped5", seed=1, extras_dir=tmp_path, show_progress=False)  # type: ignore[arg-type]
    policy = CPGBipedLearner(cfg).learn(None, ctx)
    assert policy.learning_curve.shape == (3,) and policy.theta.shape == (9216 * 4 + 4,)
    assert policy.seed == 1 and policy.algorithm == "actor_critic"
    assert policy.config["trials_to_success"] == -1 and policy.config["success_streak_mean_distance_m"] is None
    assert policy.config["trials_to_walking"] == -1 and policy.config["walk_distance_m"] > 0
    default = CPGBipedLearner(CPGBipedConfig(trials=2, trial_seconds=1.0, plot=False)).learn(None, ctx)
    assert default.algorithm == "cmaes" and default.theta.shape == (20,)  # CMA-ES: [learned θ, its spread]
    assert (tmp_path / "learning_curve.png").exists()  # type: ignore[operator]
    with pytest.raises(ConfigError, match=r"^basis_width = 0\.0: must be > 0$"):
        CPGBipedLearner(CPGBipedConfig(trials=1, basis_width=0.0)).learn(None, ctx)


def test_entry_point_is_registered() -> None:
    eps = [ep for ep in md.entry_points(group="synergy") if ep.name == "cpg_biped"]
    assert eps, "pip install -e plugins/cpg_biped registers the entry point"
    module = eps[0].load()
    assert CPGBipedLearner in module.synergy_learners()


def _first_streak(falls: list[bool], distances: list[float], success_distance: float) -> int | None:
    """The trial count at the end of the first SUCCESS_RUN successive trials that did not fall and went at least
    ``success_distance``, computed from the recorded trials."""
    streak = 0
    for i, (fell, dist) in enumerate(zip(falls, distances, strict=True)):
        streak = 0 if fell or dist < success_distance else streak + 1
        if streak == SUCCESS_RUN:
            return i + 1
    return None


def test_a_success_distance_makes_only_walking_trials_count() -> None:
    """For any seed: the success distance changes only which trials count, not the learning; a reported success
    ends the first streak of SUCCESS_RUN trials that each walked that far without falling; with a success distance
    no trial reaches, no success is ever reported (and stop_at_success runs every trial)."""
    def run(seed: int, success_distance: float, stop: bool = False) -> LearningResult:
        learner = CPGLearner(Walker(WalkerParams(trial_seconds=1.0)), params=LearningConfig(beta_mu=40.0),
                             seed=seed, success_distance=success_distance)
        return learner.run(30, stop_at_success=stop)

    for seed in (0, 5):
        plain = run(seed, 0.0)
        for distance in [0.0, *np.percentile(plain.distances, [10, 50])]:
            strict = run(seed, float(distance)) if distance else plain
            assert (strict.falls, strict.distances, strict.returns) == (plain.falls, plain.distances, plain.returns)
            tts = strict.trials_to_success
            assert tts == _first_streak(strict.falls, strict.distances, float(distance))
            if tts is not None:
                streak = slice(tts - SUCCESS_RUN, tts)
                assert not any(strict.falls[streak]) and min(strict.distances[streak]) >= distance
        never = run(seed, 1000.0, stop=True)
        assert never.trials_to_success is None and len(never.falls) == 30
    with pytest.raises(ValueError, match="success_distance"):
        CPGLearner(Walker(WalkerParams()), success_distance=-1.0)
