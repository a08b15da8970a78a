"""Symmetric-sampling PGPE (pipeline.learning.pgpe): the update equations, learning on known returns, bounds,
determinism and the argument checks. The "episodes" are closed-form returns, so every number is exact."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.learning.pgpe import PGPE

TARGET = np.array([0.5, -1.0, 2.0])


def quadratic(theta: np.ndarray) -> float:
    """A return that peaks at TARGET."""
    return -float(np.sum((theta - TARGET) ** 2))


def learn(pgpe: PGPE, pairs: int, seed: int) -> list[float]:
    rng = np.random.default_rng(seed)
    returns: list[float] = []
    for _ in range(pairs):
        eps = pgpe.sample(rng)
        r_plus, r_minus = quadratic(pgpe.mean + eps), quadratic(pgpe.mean - eps)
        returns += [r_plus, r_minus]
        pgpe.update(eps, r_plus, r_minus, returns)
    return returns


def test_the_mean_step_is_the_scaled_pair_difference() -> None:
    pgpe = PGPE(3, sigma=0.5, alpha_mean=0.2, window=4, min_scale=0.01)
    eps = np.array([0.1, -0.2, 0.3])
    history = [9.0, -5.0, 1.0, 3.0, 2.0, 0.0]  # the last 4 give b = 1.5, c = std([1, 3, 2, 0]) = √1.25
    step = pgpe.update(eps, 2.0, 0.0, history)
    c = np.sqrt(1.25)
    np.testing.assert_allclose(step, 0.2 * eps * (2.0 - 0.0) / (2 * c), rtol=1e-12)
    np.testing.assert_allclose(pgpe.mean, step)
    np.testing.assert_array_equal(pgpe.std, 0.5)  # alpha_sigma = 0 keeps s fixed


def test_baseline_and_scale_use_the_window_and_the_minimum_scale() -> None:
    pgpe = PGPE(2, sigma=1.0, alpha_mean=0.1, window=3, min_scale=0.5)
    assert pgpe.baseline_and_scale([]) == (0.0, 0.5)
    assert pgpe.baseline_and_scale([100.0, 4.0, 4.0, 4.0]) == (4.0, 0.5)  # equal returns: c is min_scale
    b, c = pgpe.baseline_and_scale([100.0, 0.0, 2.0, 4.0])
    assert b == pytest.approx(2.0) and c == pytest.approx(np.std([0.0, 2.0, 4.0]))


@pytest.mark.parametrize("rule", ["log", "additive"])
def test_the_std_grows_along_a_perturbation_that_beat_the_baseline(rule: Literal["log", "additive"]) -> None:
    pgpe = PGPE(2, sigma=1.0, alpha_mean=0.1, alpha_sigma=0.1, min_scale=1.0, sigma_bounds=(0.2, 2.0),
                sigma_update=rule)
    eps = np.array([2.0, 0.5])  # ε² > s² on the first parameter, < s² on the second
    pgpe.update(eps, 3.0, 3.0, [0.0, 0.0, 3.0, 3.0])  # pair mean 3 above the baseline 1.5, c = 1.5
    r = (3.0 - 1.5) / 1.5
    step = 0.1 * r * (eps**2 - 1.0)
    np.testing.assert_allclose(pgpe.std, np.exp(step) if rule == "log" else 1.0 + step)
    assert pgpe.std[0] > 1.0 > pgpe.std[1]
    np.testing.assert_array_equal(pgpe.mean, 0.0)  # equal returns in the pair: no mean step


def null_run(rule: Literal["log", "additive"], pairs: int, seed: int) -> np.ndarray:
    """log(s / s₀) after ``pairs`` updates whose returns carry no information about ε (drawn independently)."""
    pgpe = PGPE(200, sigma=0.01, alpha_mean=0.1, alpha_sigma=0.05, sigma_bounds=(1e-3, 1e3), sigma_update=rule)
    rng, returns = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    history: list[float] = []
    for _ in range(pairs):
        eps = pgpe.sample(rng)
        r_plus, r_minus = returns.normal(5.0, 2.0, 2)
        history += [float(r_plus), float(r_minus)]
        pgpe.update(eps, r_plus, r_minus, history)
    return np.asarray(np.log(pgpe.std / 0.01))


def test_uninformative_returns_do_not_shrink_the_std_under_the_log_rule() -> None:
    # 500 pairs (1000 episodes) of noise: under the additive rule log s drifts by about −α_s² E[r²] per pair
    # (Jensen; here −0.56 to −0.82 over the mean of 200 parameters for seeds 5-7); under the log rule log s is a
    # martingale: its mean over the 200 parameters stays within its sampling error (about 0.08) of 0
    additive, log = null_run("additive", 500, seed=5), null_run("log", 500, seed=5)
    assert additive.mean() < -0.4
    assert abs(log.mean()) < 0.3


def test_the_std_stays_within_its_bounds() -> None:
    pgpe = PGPE(1, sigma=1.0, alpha_mean=0.1, alpha_sigma=10.0, sigma_bounds=(0.5, 1.5))
    pgpe.update([5.0], 10.0, 10.0, [0.0] * 10 + [10.0, 10.0])  # a large ε did well: s grows, to its ceiling
    assert pgpe.std[0] == 1.5
    pgpe.update([0.0], 10.0, 10.0, [0.0] * 10 + [10.0, 10.0])  # a small ε did well: s shrinks, to its floor
    assert pgpe.std[0] == 0.5


def test_it_climbs_to_the_peak_of_a_known_return() -> None:
    pgpe = PGPE(3, sigma=0.3, alpha_mean=0.1, alpha_sigma=0.05, window=20, min_scale=1e-3)
    returns = learn(pgpe, pairs=600, seed=3)
    np.testing.assert_allclose(pgpe.mean, TARGET, atol=0.1)
    assert np.mean(returns[-40:]) > np.mean(returns[:40]) + 3.0  # from about -5.25 at m = 0 to near 0


def test_the_same_seed_gives_the_same_run() -> None:
    runs = []
    for _ in range(2):
        pgpe = PGPE(3, sigma=[0.2, 0.3, 0.4], alpha_mean=0.1, alpha_sigma=0.05)
        runs.append((learn(pgpe, pairs=30, seed=11), pgpe.mean.copy(), pgpe.std.copy()))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])


def test_start_values_resume_a_run() -> None:
    pgpe = PGPE(2, sigma=0.5, alpha_mean=0.1, mean=[1.0, 2.0], std=[0.1, 0.2])
    np.testing.assert_array_equal(pgpe.mean, [1.0, 2.0])
    np.testing.assert_array_equal(pgpe.std, [0.1, 0.2])
    np.testing.assert_array_equal(pgpe.sigma0, [0.5, 0.5])  # the bounds stay relative to s₀


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"sigma": 0.0}, "sigma must be a finite number > 0"),
    ({"sigma": [0.1, -1.0]}, "sigma must be a finite number > 0"),
    ({"alpha_mean": 0.0}, "alpha_mean must be a finite number > 0"),
    ({"alpha_sigma": -0.1}, "alpha_sigma must be a finite number >= 0"),
    ({"window": 0}, "window must be a finite number > 0"),
    ({"sigma_update": "multiplicative"}, "sigma_update must be 'log' or 'additive', got 'multiplicative'"),
    ({"mean": [0.0, np.nan]}, "mean: contains NaN"),
    ({"std": [1.0, 1.0, 1.0]}, r"std: expected shape \(2\)"),
])
def test_bad_arguments_are_refused_with_the_fix(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"n": 2, "sigma": 0.5, "alpha_mean": 0.1, **kwargs}
    with pytest.raises((ConfigError, InputError), match=match):
        PGPE(**args)  # type: ignore[arg-type]


def test_a_perturbation_of_the_wrong_size_is_refused() -> None:
    with pytest.raises(InputError, match=r"eps: expected shape \(3\), got \(2,\)"):
        PGPE(3, sigma=0.5, alpha_mean=0.1).update([0.1, 0.2], 1.0, 0.0, [1.0, 0.0])
