"""The solver's per-solve setup after issue #24's second pass: the kernels against the numpy code they replace, bit
for bit (the joint box's intersection, the floor rows, the LU's vectorised row updates), and what the solver keeps
between solves (the stacked task weights shared by the tasks, the diagonal tasks' plan, the floor buffers, FrameIK's
rows at once) against a fresh problem: weights, limits, hard flags and tasks changed between solves reach the next
solve, also with a second problem over the same tasks (riley's torque relief)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from pipeline.robot.ik import (
    Damping,
    FloorPoints,
    FramePosition,
    IKConfig,
    IKProblem,
    JointBounds,
    Kinematics,
    Posture,
    VelocityBounds,
)
from pipeline.robot.ik.compiled_step import _lu_solve
from pipeline.robot.ik.constraints import intersect_box

from .test_ik_speed import _retargeting_ik


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _numpy_intersection(lo_q, hi_q, lo_c, hi_c):
    """The solver's intersection of before (numpy)."""
    lo_n, hi_n = np.maximum(lo_q, lo_c), np.minimum(hi_q, hi_c)
    empty = lo_n > hi_n
    edge = np.where(lo_c > hi_q, hi_q, lo_q)
    lo_n[empty] = hi_n[empty] = edge[empty]
    return lo_n, hi_n


def test_the_box_intersection_is_numpys():
    rng = np.random.default_rng(24)
    missed = 0
    for _ in range(200):
        lo_q = rng.normal(size=12)
        hi_q = lo_q + rng.exponential(size=12)
        lo_c = rng.normal(size=12) * 2
        hi_c = lo_c + rng.exponential(size=12)
        lo_c[:2], hi_c[2] = -np.inf, np.inf
        lo_c[3], hi_c[3] = hi_q[3], hi_q[3] + 1  # touching edges, equal values
        lo_c[4] = hi_c[4] = np.nan if rng.random() < 0.2 else lo_c[4]
        want = _numpy_intersection(lo_q, hi_q, lo_c, hi_c)
        lo, hi = lo_q.copy(), hi_q.copy()
        intersect_box(lo, hi, lo_c, hi_c)
        np.testing.assert_array_equal(lo, want[0])
        np.testing.assert_array_equal(hi, want[1])
        missed += int(((lo_c > hi_q) | (hi_c < lo_q)).sum())
    assert missed > 100  # boxes that miss are pinned to the edge, not only overlapping ones


def _textbook_lu(a, b):
    """``_lu_solve``'s elimination before the row updates were vectorised (getf2's loops)."""
    n = len(b)
    for k in range(n):
        p = k + int(np.argmax(np.abs(a[k:, k])))
        if a[p, k] == 0.0:
            return False
        if p != k:
            a[[k, p]] = a[[p, k]]
            b[[k, p]] = b[[p, k]]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f != 0.0:
                a[i, k] = f
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]
    return True


def test_the_vectorised_lu_is_the_textbook_elimination_bit_for_bit():
    rng = np.random.default_rng(7)
    for n in (1, 5, 17, 36):
        a = rng.normal(size=(n, n))
        a[rng.random((n, n)) < 0.4] = 0.0  # zero multipliers skipped, as a KKT system's
        a += np.diag(np.where(rng.random(n) < 0.5, 3.0, -1e-8))  # a softened equality block's small pivots
        b = rng.normal(size=n)
        a1, b1, a2, b2 = a.copy(), b.copy(), a.copy(), b.copy()
        assert _lu_solve(a1, b1) == _textbook_lu(a2, b2)
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(a1, a2)
    singular = np.zeros((3, 3))
    assert not _lu_solve(singular, np.ones(3))


def test_floor_rows_into_a_buffer_are_the_rows(robot):
    kin = Kinematics(robot)
    kin.update(robot.random_q(np.random.default_rng(2)))
    floor = FloorPoints(robot.frame_id(robot.keypoint_frame("left_foot")), [[0.05, 0.02, 0.0], [-0.04, -0.03, 0.01]])
    rows, z = floor.rows(kin)
    into_rows, into_z = np.full_like(rows, np.nan), np.full_like(z, np.nan)
    floor.rows_into(kin, into_rows, into_z)
    np.testing.assert_array_equal(into_rows, rows)
    np.testing.assert_array_equal(into_z, z)
    assert np.count_nonzero(rows) > 10


def _problem(robot, kin, weight=1.0):
    stand = robot.pose_q("stand")
    hand = FramePosition(robot.frame_id(robot.keypoint_frame("left_hand")), weight=weight)
    foot = FramePosition(robot.frame_id(robot.keypoint_frame("right_foot")), weight=weight)
    kin.update(stand)
    hand.target = kin.translation(hand.frame) + np.array([0.05, 0.03, 0.04])
    foot.target = kin.translation(foot.frame).copy()
    posture = Posture(robot, stand, weight=1e-3)
    return [hand, foot, posture, Damping(robot, 1e-4)], stand


def test_weights_changed_between_solves_reach_the_next_solve(robot):
    """Weights set by scalar, by array, by ``fill_weight`` and through another problem over the same tasks (whose
    solve shares them into its own array), a diagonal task's weight filled in place and its hard flag and softening
    (what the solver keeps between solves while no weight or softening is set): each solve equals a fresh problem's
    over copies of the tasks as set."""
    kin = Kinematics(robot)
    tasks, stand = _problem(robot, kin)
    bounds = [JointBounds(robot)]
    kept, other = IKProblem(kin, tasks, bounds), IKProblem(kin, [*tasks[:2], tasks[3]], bounds)
    config = IKConfig(iterations=3)
    hand, foot, posture, _ = tasks
    changes = [lambda: None, lambda: setattr(hand, "weight", 0.2), lambda: setattr(foot, "weight", [0.0, 1.0, 3.0]),
               lambda: hand.fill_weight(5.0), lambda: other.solve(stand, config),
               lambda: setattr(foot, "weight", 2.0), lambda: setattr(posture, "weight", np.full(robot.nv, 0.1)),
               lambda: setattr(hand, "hard", True), lambda: setattr(posture, "weight", 0.3),
               lambda: posture.fill_weight(0.05), lambda: setattr(posture, "hard", True),
               lambda: setattr(posture, "softening", 1e-3)]
    results = []
    for change in changes:
        change()
        fresh_kin = Kinematics(robot)
        fresh_tasks, _ = _problem(robot, fresh_kin)
        for mine, copy in zip(tasks, fresh_tasks, strict=True):
            copy.weight, copy.hard, copy.softening = np.array(mine.weight), mine.hard, np.array(mine.softening)
        got = kept.solve(stand, config).q
        want = IKProblem(fresh_kin, fresh_tasks, [JointBounds(robot)]).solve(stand, config).q
        np.testing.assert_array_equal(got, want)
        results.append(got)
    assert len({r.tobytes() for r in results}) >= 9  # the changes changed the solution


def test_limits_changed_between_solves_reach_the_next_solve(robot):
    kin = Kinematics(robot)
    tasks, stand = _problem(robot, kin)
    joints, velocity = JointBounds(robot), VelocityBounds(robot, 1.0, dt=0.01)
    velocity.reference = stand
    problem = IKProblem(kin, tasks, [joints, velocity])
    config = IKConfig(iterations=3)
    wide = problem.solve(stand, config).q
    velocity.limit = 0.2  # tighter: every joint within 0.002 rad of the reference
    tight = problem.solve(stand, config).q
    assert np.abs(tight[7:] - stand[7:]).max() <= 0.002 + 1e-12 < np.abs(wide[7:] - stand[7:]).max()
    joints.upper = np.minimum(joints.upper, stand[7:])  # no joint above the stand pose
    capped = problem.solve(stand, config).q
    assert np.all(capped[7:] <= stand[7:] + 1e-12)
    np.testing.assert_array_equal(
        capped, IKProblem(kin, tasks, [joints, velocity]).solve(stand, config).q)  # = a fresh problem's


def test_frame_ik_rows_at_once_follow_a_second_problem_and_replaced_tasks(robot):
    """FrameIK writes a frame's point and orientation weights into its problem's array at once; a second problem
    over its tasks (the torque relief's) solving in between, and tasks replaced before ``set_floor_corners``, give
    the solutions of FrameIKs that never shared (fresh ones per frame)."""
    from pipeline.robot.ik import FrameTargets

    ik, p = _retargeting_ik(robot, plain=False)
    relief = IKProblem(ik.kin, list(ik.tasks), ik.constraints)
    stand = robot.pose_q("stand")
    pos0, rot0 = ik.placements(stand)
    q = stand.copy()
    rng = np.random.default_rng(11)
    for t in range(6):
        weights = np.r_[rng.uniform(0.0, 2.0, p), 20.0, 20.0]
        targets = FrameTargets(pos0 + rng.normal(scale=0.01, size=pos0.shape), weights, rot0, [20.0, 20.0, 0.05],
                               hard_points=np.r_[np.zeros(p, bool), True, t % 2 == 0],
                               hard_rotations=[True, t % 2 == 0, False])
        fresh, _ = _retargeting_ik(robot, plain=False)
        want = fresh.solve(q, targets, q, dt=0.01, iterations=2)
        got = ik.solve(q, targets, q, dt=0.01, iterations=2)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(relief.stacked_weights()[: 3 * p], np.repeat(weights[:p], 3))
        relief.solve(got, IKConfig(iterations=1))  # shares the tasks' weights into its own array
        q = got
    assert ik._rows_ok and ik._rows_of is ik.problem  # the rows-at-once path was the one taken
