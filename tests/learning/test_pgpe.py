"""Symmetric-sampling PGPE (pipeline.learning.pgpe): the update equations, learning on known returns, bounds,
determinism and the argument checks. The "episodes" are closed-form returns, so every number is exact."""

from __future__ import annotations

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


def test_the_std_grows_along_a_perturbation_that_beat_the_baseline() -> None:
    pgpe = PGPE(2, sigma=1.0, alpha_mean=0.1, alpha_sigma=0.1, min_scale=1.0, sigma_bounds=(0.2, 2.0))
    eps = np.array([2.0, 0.5])  # ε² > s² on the first parameter, < s² on the second
    pgpe.update(eps, 3.0, 3.0, [0.0, 0.0, 3.0, 3.0])  # pair mean 3 above the baseline 1.5, c = 1.5
    r = (3.0 - 1.5) / 1.5
    np.testing.assert_allclose(pgpe.std, 1.0 + 0.1 * r * (eps**2 - 1.0) / 1.0)
    assert pgpe.std[0] > 1.0 > pgpe.std[1]
    np.testing.assert_array_equal(pgpe.mean, 0.0)  # equal returns in the pair: no mean step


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
