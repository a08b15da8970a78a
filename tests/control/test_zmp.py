"""ZMP from contact forces (pipeline.control.zmp, dissertation App. B): the point of zero horizontal moment."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.zmp import zmp_from_contact_forces


def horizontal_moment_about(p: np.ndarray, points: np.ndarray, forces: np.ndarray, ground_z: float) -> np.ndarray:
    """(Mx, My) of the contact forces about the ground point (p, ground_z)."""
    arm = points - np.array([p[0], p[1], ground_z])
    return np.cross(arm, forces).sum(axis=0)[:2]


def test_one_vertical_force_gives_its_point() -> None:
    np.testing.assert_allclose(zmp_from_contact_forces([[0.1, -0.2, 0.0]], [[0.0, 0.0, 30.0]]), [0.1, -0.2])


def test_vertical_forces_give_their_centre_of_pressure() -> None:
    points = [[0.0, 0.0, 0.0], [0.2, 0.1, 0.0]]
    forces = [[0.0, 0.0, 10.0], [0.0, 0.0, 30.0]]
    np.testing.assert_allclose(zmp_from_contact_forces(points, forces), [0.15, 0.075])


def test_the_horizontal_moment_vanishes_about_the_zmp_for_random_contacts() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        points = rng.uniform(-0.1, 0.1, (4, 3)) + np.array([0.0, 0.0, 0.02])
        forces = rng.normal(0.0, 3.0, (4, 3)) + np.array([0.0, 0.0, 20.0])  # pushing up, with friction
        ground = float(rng.uniform(-0.01, 0.01))
        p = zmp_from_contact_forces(points, forces, ground_z=ground)
        np.testing.assert_allclose(horizontal_moment_about(p, points, forces, ground), 0.0, atol=1e-12)


def test_a_friction_force_above_the_ground_shifts_the_zmp() -> None:
    """A forward push 5 cm above the ground on a 100 N contact moves the ZMP back by 5 cm × 10/100."""
    p = zmp_from_contact_forces([[0.0, 0.0, 0.05]], [[10.0, 0.0, 100.0]])
    np.testing.assert_allclose(p, [-0.005, 0.0])
    np.testing.assert_allclose(zmp_from_contact_forces([[0.0, 0.0, 0.05]], [[10.0, 0.0, 100.0]], ground_z=0.05),
                               [0.0, 0.0])


@pytest.mark.parametrize(("points", "forces"), [
    (np.zeros((0, 3)), np.zeros((0, 3))),  # no contact
    ([[0.0, 0.0, 0.0]], [[5.0, 0.0, 0.0]]),  # no normal force
    ([[0.0, 0.0, 0.0]], [[0.0, 0.0, -10.0]]),  # pulling down: no support
])
def test_no_support_gives_nan(points: object, forces: object) -> None:
    assert np.isnan(zmp_from_contact_forces(points, forces)).all()  # type: ignore[arg-type]
