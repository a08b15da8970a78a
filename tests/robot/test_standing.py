"""HOAP-2 stands for 10 s in MuJoCo at 1 ms under its position servos; ZMP stays in the support polygon."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation

from ._stand import stand


@pytest.fixture(scope="module")
def standing():
    robot = load_robot("hoap2")
    sim, z0, states, heights, _ = stand(robot)
    return robot, sim, z0, states, heights


def test_stands_10_s_without_falling(standing):
    _, sim, z0, states, heights = standing
    assert sim.time == pytest.approx(10.0, abs=1e-9)
    assert np.max(np.abs(heights - z0)) < 0.005
    assert all(s.left and s.right for s in states)
    assert not any(s.other_ground_contact for s in states)


def test_zmp_stays_inside_the_support_polygon(standing):
    _, _, _, states, _ = standing
    margins = np.array([s.margin for s in states])
    assert np.all(np.isfinite(margins))
    assert margins.min() > 0.005


def test_contact_forces_carry_the_robot_weight():
    robot = load_robot("hoap2")
    sim = Simulation(robot)
    sim.reset(robot.pose_q("stand"))
    sim.step(n=8000)
    # at rest, the ZMP from contact forces is the CoM's ground projection
    state = sim.contact_state()
    assert np.allclose(state.zmp, sim.com()[:2], atol=5e-5)
    import mujoco

    total = np.zeros(6)
    fz = 0.0
    for i in range(sim.data.ncon):
        mujoco.mj_contactForce(sim.model, sim.data, i, total)
        fz += total[0]
    assert fz == pytest.approx(robot.mass * 9.81, rel=0.01)
