"""Zero-weight frame tasks cost nothing in the compiled step (issue #24): :func:`pipeline.robot.ik.frame_rows.
soft_weights` marks a soft frame task of weight 0 skipped, the batched rows leave its rows alone,
:func:`pipeline.robot.ik.compiled_step.normal_equations` never reads a row of weight 0, and a solve that skips gives
the same configuration, bit for bit, as one that computes every row (on HOAP-2, weights switching on and off)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot import load_robot
from pipeline.robot.ik import (
    FrameOrientation,
    FramePosition,
    IKConfig,
    IKProblem,
    JointBounds,
    Kinematics,
    Posture,
    VelocityBounds,
)
from pipeline.robot.ik.compiled_step import normal_equations
from pipeline.robot.ik.frame_rows import OrientationRows, PointRows, soft_weights
from pipeline.robot.ik.tasks import Damping


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _frames(robot) -> list[int]:
    return [robot.frame_id(robot.keypoint_frame(k)) for k in robot.description.frames]


def test_soft_weights_are_the_numpy_ones_and_mark_idle_frame_tasks() -> None:
    rng = np.random.default_rng(5)
    weights = rng.uniform(0.0, 3.0, size=15)
    weights[3:6] = 0.0  # task 1: soft, weight 0 -> skipped
    weights[6:9] = 0.0  # task 2: weight 0 but hard -> kept (its rows are equalities)
    weights[9:11] = 0.0  # task 3: one row of weight > 0 -> kept
    weights[12:15] = 0.0  # task 4: weight 0, not a frame task (-1 already)
    hard = np.zeros(15, dtype=bool)
    hard[6:9] = True
    bounds = np.array([0, 3, 6, 9, 12, 15], dtype=np.intp)
    frames = np.array([4, 7, 9, 11, -1], dtype=np.intp)
    sw, live = np.empty(15), np.empty(5, dtype=np.intp)
    soft_weights(weights, hard, sw, bounds, frames, live, True)
    np.testing.assert_array_equal(sw, np.sqrt(weights) * ~hard)
    assert live.tolist() == [4, -1, 9, 11, -1]
    soft_weights(weights, hard, sw, bounds, frames, live, False)  # not skipping: every frame task live
    assert live.tolist() == frames.tolist()


def test_batched_rows_leave_a_skipped_task_alone(robot) -> None:
    rng = np.random.default_rng(8)
    kin = Kinematics(robot)
    ids = _frames(robot)[:4]
    points = [FramePosition(f, rng.normal(size=3)) for f in ids]
    rotations = [FrameOrientation(f, pin.exp3(rng.normal(size=3))) for f in ids]
    live = np.array(ids, dtype=np.intp)
    live[2] = -1
    full = [(np.empty((12, robot.nv)), np.empty(12)) for _ in range(2)]
    part = [(np.full((12, robot.nv), 7.0), np.full(12, 7.0)) for _ in range(2)]
    groups = [(PointRows(kin, points, *full[0]), PointRows(kin, points, *part[0], live), full[0], part[0]),
              (OrientationRows(kin, rotations, *full[1]), OrientationRows(kin, rotations, *part[1], live), full[1],
               part[1])]
    kin.update(robot.random_q(rng))
    for every, skipping, (jac, err), (pjac, perr) in groups:
        every.load_targets()
        skipping.load_targets()
        every.compute()
        skipping.compute()
        kept = np.r_[0:6, 9:12]
        np.testing.assert_array_equal(pjac[kept], jac[kept])
        np.testing.assert_array_equal(perr[kept], err[kept])
        assert (pjac[6:9] == 7.0).all() and (perr[6:9] == 7.0).all()  # untouched


def test_normal_equations_never_read_a_row_of_weight_zero() -> None:
    rng = np.random.default_rng(2)
    jac, err = rng.normal(size=(9, 5)), rng.normal(size=9)
    sw = rng.uniform(0.5, 2.0, size=9)
    sw[3:6] = 0.0
    diag_w, no_pull = rng.uniform(0.1, 1.0, size=5), np.zeros((0, 5))
    args = (diag_w, no_pull, np.zeros((0, 5)), np.zeros(0, dtype=np.intp))
    h, g = normal_equations(jac, err, sw, *args)
    jac[3:6], err[3:6] = np.nan, np.inf  # rows of weight 0 holding anything (a skipped task's, never set)
    h2, g2 = normal_equations(jac, err, sw, *args)
    np.testing.assert_array_equal(h2, h)
    np.testing.assert_array_equal(g2, g)
    keep = np.r_[0:3, 6:9]
    h3, g3 = normal_equations(jac[keep], err[keep], sw[keep], *args)  # the same as without those rows
    np.testing.assert_array_equal(h3, h)
    np.testing.assert_array_equal(g3, g)


def _problem(robot, rng: np.random.Generator) -> tuple[IKProblem, list[FramePosition], list[FrameOrientation]]:
    kin = Kinematics(robot)
    ids = _frames(robot)
    q0 = robot.pose_q("stand")
    points = [FramePosition(f, robot.frame_placement(robot.model.frames[f].name, q0)[0] + rng.normal(0, 0.02, 3))
              for f in ids]
    rotations = [FrameOrientation(f, pin.exp3(rng.normal(0, 0.2, 3))) for f in ids[:3]]
    tasks = [*points, *rotations, Posture(robot, q0, weight=np.full(robot.nv, 1e-4)), Damping(robot, 1e-6)]
    velocity = VelocityBounds(robot, 5.0)
    velocity.reference, velocity.dt = q0, 0.02
    return IKProblem(kin, tasks, [JointBounds(robot), velocity]), points, rotations


def test_a_solve_that_skips_is_the_solve_that_computes_every_row(robot) -> None:
    """Two identical problems solved frame after frame, one with ``residuals=False`` (zero-weight frame tasks
    skipped), one with ``residuals=True`` (every row computed): the same q, bit for bit, while tasks' weights
    switch between 0 and > 0 (a task skipped, then live again) and one point is held hard at weight 0."""
    q0 = robot.pose_q("stand")
    made = [_problem(robot, np.random.default_rng(11)) for _ in range(2)]
    rng = np.random.default_rng(4)
    q = [q0.copy(), q0.copy()]
    config = IKConfig(iterations=3, release_bounds=True)
    skipped = 0
    for frame in range(12):
        wp = rng.uniform(0.5, 2.0, size=len(made[0][1])) * (rng.uniform(size=len(made[0][1])) > 0.4)
        wr = rng.uniform(0.5, 2.0, size=len(made[0][2])) * (rng.uniform(size=len(made[0][2])) > 0.5)
        hard = frame % 3 == 0
        for k, (problem, points, rotations) in enumerate(made):
            for task, w in zip(points, wp.tolist(), strict=True):
                task.weight = w
                task.hard = False
            points[0].hard, points[0].weight = hard, 0.0 if hard else points[0].weight
            for rtask, w in zip(rotations, wr.tolist(), strict=True):
                rtask.weight = w
            q[k] = problem.solve(q[k], config, residuals=k == 1).q
        np.testing.assert_array_equal(q[0], q[1], err_msg=f"frame {frame}")
        skipped += int(((made[0][0]._live < 0) & (made[0][0]._frames >= 0)).sum())
        assert not ((made[1][0]._live < 0) & (made[1][0]._frames >= 0)).any()  # residuals wanted: none skipped
    assert skipped > 10  # the skipping solve did skip
    assert not np.array_equal(q[0], q0)
