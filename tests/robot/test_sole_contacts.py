"""pipeline.robot.sole_contacts: the contact log gives Simulation.contact_state's figures to the bit (issue #24)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.support import convex_hull, signed_distance
from pipeline.robot import load_robot
from pipeline.robot.simulation import ContactState, Simulation
from pipeline.robot.sole_contacts import ContactLog, distance_inside, hull_of


def random_walk(robot_name: str, samples: int, seed: int, chunk: int, contacts_per_sample: int
                ) -> tuple[ContactLog, list[ContactState], list[bool]]:
    """A seeded random walk of the joint targets from the stand pose (the robot stumbles and falls), logged every
    10 ms; returns the log and the reference contact states of the same samples."""
    robot = load_robot(robot_name)
    sim = Simulation(robot, 0.001)
    sim.reset(robot.pose_q("stand"))
    log = ContactLog(sim, samples, chunk=chunk, contacts_per_sample=contacts_per_sample)
    rng = np.random.default_rng(seed)
    target = robot.split_q(robot.pose_q("stand"))[2]
    reference: list[ContactState] = []
    others: list[bool] = []
    for _ in range(samples):
        target = np.clip(target + rng.normal(0.0, 0.05, robot.n), robot.lower, robot.upper)
        sim.step(target, 10)
        sim.sync()
        others.append(log.add())
        reference.append(sim.contact_state())
    return log, reference, others


@pytest.mark.parametrize(("robot_name", "seed", "chunk", "per_sample"),
                         [("hoap2", 0, 1024, 8), ("g1", 1, 7, 8), ("kid", 2, 50, 1)])
def test_the_log_gives_the_contact_states_of_the_simulation_bit_for_bit(robot_name: str, seed: int, chunk: int,
                                                                         per_sample: int) -> None:
    """All 300 samples in one chunk, or in chunks of 7 and 50 (the figures made as the log goes); per_sample = 1
    grows the buffers while logging (the kid has up to 8 sole contacts at a time)."""
    log, reference, others = random_walk(robot_name, 300, seed, chunk, per_sample)
    touch, zmp, margin = log.states()
    np.testing.assert_array_equal(touch, [(s.left, s.right) for s in reference])
    np.testing.assert_array_equal(zmp, np.array([s.zmp for s in reference]))  # NaN where NaN
    np.testing.assert_array_equal(margin, [s.margin for s in reference])
    assert others == [s.other_ground_contact for s in reference]
    positions = log.sole_positions()
    assert positions.shape == (300, 2, 3)
    # the walk covers what the figures distinguish: double, single and no support, and a fall onto other geoms
    kinds = {(s.left, s.right) for s in reference}
    assert {(True, True), (False, False)} <= kinds and len(kinds) >= 3
    assert any(others) and not all(others)
    assert np.isfinite(margin).any() and np.isnan(margin).any()


def test_the_float_hull_and_distance_are_the_support_modules_to_the_bit() -> None:
    """hull_of and distance_inside repeat pipeline.control.support's convex_hull and signed_distance on lists:
    random points rounded so that repeated and collinear points occur (the corners of two soles side by side
    are nearly collinear), down to one and two points, and NaN or far points."""
    rng = np.random.default_rng(4)
    for trial in range(500):
        n = int(rng.integers(1, 10))
        pts = np.round(rng.standard_normal((n, 2)), int(rng.integers(0, 3)))
        hull = hull_of(pts.tolist())
        np.testing.assert_array_equal(np.array(hull, dtype=float).reshape(-1, 2), convex_hull(pts))
        for p in (rng.standard_normal(2), 10 * rng.standard_normal(2), pts[0], np.array([np.nan, 0.0])):
            expected = signed_distance(p, convex_hull(pts))
            got = distance_inside(float(p[0]), float(p[1]), hull)
            assert got == expected or (np.isnan(got) and np.isnan(expected)), (trial, pts, p)
    assert np.isnan(distance_inside(0.0, 0.0, []))
