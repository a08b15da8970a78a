"""ZMP-feasible CoM re-planning: projection into the support polygon and the cart-table boundary-value CoM."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.lip_plan import cart_table_zmp_discrete, com_for_zmp, project_into_polygon
from pipeline.control.point_mass_zmp import GRAVITY, second_derivative, zmp_cart_table
from pipeline.errors import InputError

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_projection_keeps_inside_points_and_moves_outside_ones_to_the_nearest_edge_or_corner():
    np.testing.assert_array_equal(project_into_polygon([0.3, 0.6], SQUARE), [0.3, 0.6])
    np.testing.assert_allclose(project_into_polygon([1.5, 0.4], SQUARE), [1.0, 0.4])
    np.testing.assert_allclose(project_into_polygon([-0.2, -0.3], SQUARE), [0.0, 0.0])
    np.testing.assert_allclose(project_into_polygon([0.5, 2.0], SQUARE), [0.5, 1.0])
    np.testing.assert_allclose(project_into_polygon([3.0, 1.0], [[0.0, 0.0], [2.0, 0.0]]), [2.0, 0.0])
    np.testing.assert_allclose(project_into_polygon([3.0, 1.0], [[0.5, 0.5]]), [0.5, 0.5])


def test_projection_of_random_points_is_the_nearest_boundary_point_by_brute_force():
    rng = np.random.default_rng(0)
    edge = np.linspace(0.0, 1.0, 2001)
    boundary = np.concatenate([np.c_[edge, 0 * edge], np.c_[1 + 0 * edge, edge], np.c_[edge, 1 + 0 * edge],
                               np.c_[0 * edge, edge]])
    for p in rng.uniform(-1.0, 2.0, size=(50, 2)):
        got = project_into_polygon(p, SQUARE)
        if np.all((p >= 0) & (p <= 1)):
            np.testing.assert_array_equal(got, p)
        else:
            best = boundary[np.argmin(np.linalg.norm(boundary - p, axis=1))]
            assert np.linalg.norm(got - best) < 1e-3


def test_com_for_zmp_reproduces_the_reference_under_the_independent_cart_table_model():
    rng = np.random.default_rng(1)
    dt, height = 0.01, 0.27
    omega = np.sqrt(GRAVITY / height)
    zmp = np.cumsum(rng.normal(0, 0.003, size=(300, 2)), axis=0)
    com = com_for_zmp(zmp, dt, omega, zmp[0], zmp[-1])
    np.testing.assert_allclose(com[0], zmp[0])
    np.testing.assert_allclose(com[-1], zmp[-1])
    com3 = np.c_[com, np.full(len(com), height)]
    acc = second_derivative(com3, dt)
    cart = zmp_cart_table(com3, acc)
    np.testing.assert_allclose(cart[1:-1], zmp[1:-1], atol=1e-10)
    np.testing.assert_allclose(cart_table_zmp_discrete(com, dt, omega), zmp[1:-1], atol=1e-12)


def test_com_for_a_zmp_step_follows_the_continuous_inverted_pendulum_solution():
    """Far from the ends, the bounded LIP solution for a ZMP step of size a at t_s is
    c = a/2 e^{ω(t − t_s)} before the step and a (1 − e^{−ω(t − t_s)}/2) after it."""
    dt, omega, a = 0.001, 6.0, 0.05
    t = np.arange(6001) * dt
    ts = 3.0005
    zmp = np.where(t > ts, a, 0.0)
    com = com_for_zmp(zmp, dt, omega, [0.0], [a])[:, 0]
    exact = np.where(t < ts, a / 2 * np.exp(omega * (t - ts)), a * (1 - np.exp(-omega * (t - ts)) / 2))
    middle = (t > 1.0) & (t < 5.0)
    assert np.max(np.abs(com[middle] - exact[middle])) < 1e-5 * a  # measured 2.2e-6 a (the step falls between samples)


def test_com_for_zmp_rejects_bad_input():
    with pytest.raises(InputError, match=r"expected zmp of shape \(N >= 3, d\), got \(2, 2\)"):
        com_for_zmp(np.zeros((2, 2)), 0.01, 6.0, [0, 0], [0, 0])
    with pytest.raises(InputError, match=r"dt and omega must be > 0, got dt=0.01, omega=0.0"):
        com_for_zmp(np.zeros((5, 2)), 0.01, 0.0, [0, 0], [0, 0])
    with pytest.raises(InputError, match=r"start and end need 2 values"):
        com_for_zmp(np.zeros((5, 2)), 0.01, 6.0, [0, 0, 0], [0, 0])
