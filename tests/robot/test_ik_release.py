"""box_solve's ``release`` (pipeline/robot/ik/solver.py): with equality rows, a step that overshoots the box far
is solved to the exact box-and-equality optimum, checked against every active set enumerated; without release
the fixed-at-the-crossed-bound heuristic can leave the equality unmet (the squat clip's period-2 flip)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from pipeline.robot.ik import box_solve

HITS = 2  # of the 12 random problems this many settle on the optimum (measured 2; the plain step: 0)


def _exact(h: np.ndarray, g: np.ndarray, c: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min ½xᵀhx − gᵀx s.t. cx = d, lo ≤ x ≤ hi by enumeration: every variable free, at lo or at hi; each choice's
    equality-constrained optimum, kept where it lies in the box; the best of those."""
    n, m = len(g), len(d)
    best, best_cost = None, np.inf
    for choice in itertools.product((0, 1, 2), repeat=n):
        fixed = np.array([k != 0 for k in choice])
        value = np.where(np.array(choice) == 1, lo, hi)
        free = ~fixed
        kkt = np.block([[h[np.ix_(free, free)], c[:, free].T], [c[:, free], np.zeros((m, m))]])
        rhs = np.r_[g[free] - h[np.ix_(free, fixed)] @ value[fixed], d - c[:, fixed] @ value[fixed]]
        sol, *_ = np.linalg.lstsq(kkt, rhs, rcond=None)
        x = np.where(fixed, value, 0.0)
        x[free] = sol[: int(free.sum())]
        if np.any(x < lo - 1e-9) or np.any(x > hi + 1e-9) or np.abs(c @ x - d).max() > 1e-7:
            continue
        cost = 0.5 * x @ h @ x - g @ x
        if cost < best_cost - 1e-12:
            best, best_cost = x, cost
    assert best is not None
    return best


def test_a_far_overshoot_breaks_the_equality_without_release_and_meets_it_with() -> None:
    """Four variables that must sum to 0 (a sole held in place by four joints), a pull far beyond the box for all:
    the heuristic fixes all four where they cross, summing to 0.2; the release gives the optimum."""
    h, g = np.eye(4), np.array([5.0, 5.0, 5.0, -15.0])
    c, d, eps = np.ones((1, 4)), np.zeros(1), np.full(1, 1e-10)
    lo, hi = np.full(4, -0.1), np.full(4, 0.1)
    plain = box_solve(h, g, c, d, lo, hi, eps)
    assert (c @ plain - d)[0] == pytest.approx(0.2, abs=1e-6)
    released = box_solve(h, g, c, d, lo, hi, eps, release=True)
    np.testing.assert_allclose(released, [1 / 30, 1 / 30, 1 / 30, -0.1], atol=1e-7)
    np.testing.assert_allclose(released, _exact(h, g, c, d, lo, hi), atol=1e-7)


def _coupled_problem(seed: int) -> tuple[np.ndarray, ...]:
    """A random coupled problem: 6 variables, 2 equality rows, a step 10-30 times the box (h, g, c, d, lo, hi, eps)."""
    rng = np.random.default_rng(seed)
    n = 6
    a = rng.normal(size=(10, n))
    h = a.T @ a + 1e-2 * np.eye(n)
    g = rng.normal(scale=rng.uniform(10, 30), size=n)
    c, d = rng.normal(size=(2, n)), rng.normal(scale=0.02, size=2)
    return h, g, c, d, np.full(n, -0.1), np.full(n, 0.1), np.full(2, 1e-10)


def test_on_coupled_problems_the_release_gives_the_optimum_or_else_the_plain_step() -> None:
    """Random coupled problems, 6 variables, 2 equality rows, steps 10-30 times the box: where the release passes
    settle, the step is the enumerated optimum (the conditions they stop on are the optimum's); where they cycle,
    it is the plain step, unchanged."""
    exact_hits = 0
    for seed in range(12):
        h, g, c, d, lo, hi, eps = _coupled_problem(seed)
        released = box_solve(h, g, c, d, lo, hi, eps, release=True)
        exact = _exact(h, g, c, d, lo, hi)
        if np.allclose(released, exact, atol=1e-6):
            exact_hits += 1
        else:
            np.testing.assert_array_equal(released, box_solve(h, g, c, d, lo, hi, eps))
    assert exact_hits >= HITS


def test_without_equality_rows_release_changes_nothing() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(30, 8)), rng.normal(scale=5.0, size=30)
    h, g = a.T @ a, a.T @ b
    lo, hi = np.full(8, -0.05), np.full(8, 0.05)
    none = (np.zeros((0, 8)), np.zeros(0))
    np.testing.assert_array_equal(box_solve(h, g, *none, lo, hi, np.zeros(0), release=True),
                                  box_solve(h, g, *none, lo, hi, np.zeros(0)))


def test_release_passes_that_meet_a_bound_set_again_stop_with_the_plain_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """The coupled problems whose release passes do not settle: they end early once a bound set repeats (each pass
    depends only on it), and box_solve then gives the plain step, as after all 12 passes."""
    from pipeline.robot.ik import box

    calls = 0
    original = box._fixed_solve

    def counting(*args: Any) -> Any:
        nonlocal calls
        calls += 1
        return original(*args)

    for seed in range(12):
        h, g, c, d, lo, hi, eps = _coupled_problem(seed)
        plain = box_solve(h, g, c, d, lo, hi, eps)
        calls = 0
        monkeypatch.setattr(box, "_fixed_solve", counting)  # counts the real solves
        released = box_solve(h, g, c, d, lo, hi, eps, release=True, passes=50)
        monkeypatch.undo()
        if not np.allclose(released, _exact(h, g, c, d, lo, hi), atol=1e-6):
            np.testing.assert_array_equal(released, plain)
            assert calls <= 20  # measured 5-17 solves in all; without the repeat test, 49 release passes
