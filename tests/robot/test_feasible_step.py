"""pipeline.robot.ik.feasible_step: the active-set step QP and the solve that holds its hard rows (issue #19)."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot import load_robot
from pipeline.robot.ik import FrameIK, FrameIKConfig, FrameTargets, IKConfig
from pipeline.robot.ik.feasible_step import qp_step, solve_holding


def _brute_force(h, g, lo, hi):
    """The box QP's minimiser by trying every set of variables at a bound (small n only)."""
    n, best, best_f = len(g), None, np.inf
    for sides in itertools.product((None, "lo", "hi"), repeat=n):
        fixed = {i: (lo[i] if s == "lo" else hi[i]) for i, s in enumerate(sides) if s}
        free = [i for i in range(n) if i not in fixed]
        x = np.zeros(n)
        for i, v in fixed.items():
            x[i] = v
        if free:
            rest = g[free] - h[np.ix_(free, list(fixed))] @ x[list(fixed)] if fixed else g[free]
            x[free] = np.linalg.solve(h[np.ix_(free, free)], rest)
        if np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12):
            f = 0.5 * x @ h @ x - g @ x
            if f < best_f:
                best, best_f = x, f
    return best


@pytest.mark.parametrize("seed", range(6))
def test_the_box_qp_finds_the_minimiser(seed):
    rng = np.random.default_rng(seed)
    n = 4
    a = rng.normal(size=(n, n))
    h = a @ a.T + 0.1 * np.eye(n)
    g = 3 * rng.normal(size=n)
    lo, hi = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
    x = qp_step(h, g, lo, hi, np.zeros((0, n)), np.zeros(0))
    assert np.allclose(x, _brute_force(h, g, lo, hi), atol=1e-9)


def test_general_rows_are_kept_and_active_ones_bind():
    h, g = np.eye(2), np.array([-2.0, -2.0])  # unconstrained minimiser (-2, -2)
    rows, bound = np.array([[1.0, 1.0]]), np.array([-1.0])  # x + y >= -1
    x = qp_step(h, g, np.full(2, -np.inf), np.full(2, np.inf), rows, bound)
    assert np.allclose(x, [-0.5, -0.5])
    assert float(rows[0] @ x) == pytest.approx(-1.0)


@pytest.fixture(scope="module")
def held_squat():
    """HOAP-2 with both soles held where they stand and the pelvis pulled 10 cm down and 5 cm forward in one frame:
    far more than one frame's joint velocity bound allows (velocity 1 rad/s at 100 Hz)."""
    robot = load_robot("hoap2")
    q = robot.pose_q("stand")
    soles = [robot.keypoint_frame("left_foot"), robot.keypoint_frame("right_foot")]
    pelvis = robot.keypoint_frame("pelvis")
    ik = FrameIK(robot, [pelvis, *soles], soles, q, FrameIKConfig(velocity_limit=1.0))
    pos, rot = ik.placements(q)
    targets = FrameTargets(points=pos + np.array([[0.05, 0.0, -0.1], [0, 0, 0], [0, 0, 0]]),
                           point_weights=[1.0, 20.0, 20.0], rotations=rot, rotation_weights=[20.0, 20.0],
                           hard_points=[False, True, True], hard_rotations=[True, True])
    ik.solve(q, targets, q, dt=0.01)  # sets the frame's targets, weights, hard flags and boxes
    return robot, ik, q, pos, rot


def test_the_holding_solve_keeps_the_held_soles_and_the_box(held_squat):
    robot, ik, q, pos, rot = held_squat
    out = solve_holding(ik.kin, q, ik.tasks, ik.constraints, iterations=3)
    now, now_rot = ik.placements(out)
    assert np.abs(now[1:] - pos[1:]).max() < 1e-5  # the soles held
    for k in range(2):
        assert np.linalg.norm(pin.log3(now_rot[k].T @ rot[k])) < 1e-4
    step = out[7:] - q[7:]
    assert np.abs(step).max() <= 0.01 * 1.0 + 1e-12  # the velocity box
    assert np.all(out[7:] >= robot.lower - 1e-12) and np.all(out[7:] <= robot.upper + 1e-12)
    target = pos[0] + np.array([0.05, 0.0, -0.1])
    assert np.linalg.norm(now[0] - target) < np.linalg.norm(pos[0] - target) - 5e-4  # the pelvis moved towards it


def test_the_holding_solve_gets_as_close_as_the_regular_one(held_squat):
    """Where the regular solve holds the soles too, the two reach the pelvis about equally (the same problem)."""
    _, ik, q, pos, _ = held_squat
    regular = ik.problem.solve(q, IKConfig(iterations=3, release_bounds=True), residuals=False).q
    holding = solve_holding(ik.kin, q, ik.tasks, ik.constraints, iterations=3)
    target = pos[0] + np.array([0.05, 0.0, -0.1])
    miss_regular = np.linalg.norm(ik.placements(regular)[0][0] - target)
    miss_holding = np.linalg.norm(ik.placements(holding)[0][0] - target)
    assert miss_holding <= miss_regular + 2e-3
