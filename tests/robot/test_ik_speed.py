"""The retargeting solver's fast paths (issue #24) against the plain ones they replace: the batched frame rows
(:mod:`pipeline.robot.ik.frame_rows`) against Pinocchio's own frame Jacobians and each task's
:meth:`~pipeline.robot.ik.tasks.Task.compute`, on HOAP-2 and G1 at random configurations."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.ik import (
    FloorPoints,
    FrameIK,
    FrameIKConfig,
    FrameOrientation,
    FramePosition,
    FrameTargets,
    Kinematics,
    VelocityBounds,
)
from pipeline.robot.ik.frame_rows import OrientationRows, PointRows, batched


@pytest.fixture(scope="module", params=["hoap2", "g1"])
def robot(request):
    return load_robot(request.param)


def _keypoint_frames(robot):
    return [robot.frame_id(robot.keypoint_frame(k)) for k in robot.description.frames]


def test_batched_rows_equal_pinocchio_frame_jacobians(robot):
    rng = np.random.default_rng(3)
    kin = Kinematics(robot)
    frames = _keypoint_frames(robot)
    points = [FramePosition(f, rng.normal(size=3)) for f in frames]
    rotations = [FrameOrientation(f, pin.exp3(rng.normal(size=3))) for f in frames[:4]]
    jac, err = np.empty((3 * len(points), robot.nv)), np.empty(3 * len(points))
    rjac, rerr = np.empty((3 * len(rotations), robot.nv)), np.empty(3 * len(rotations))
    rows, rrows = PointRows(kin, points, jac, err), OrientationRows(kin, rotations, rjac, rerr)
    rows.load_targets()
    rrows.load_targets()
    for _ in range(5):
        q = robot.random_q(rng)
        kin.update(q)  # the views read this update, no other call
        rows.compute()
        rrows.compute()
        for k, task in enumerate(points):
            j, e = np.empty((3, robot.nv)), np.empty(3)
            task.compute(kin, q, j, e)
            np.testing.assert_array_equal(jac[3 * k:3 * k + 3], j)
            np.testing.assert_array_equal(err[3 * k:3 * k + 3], e)
            full = pin.getFrameJacobian(robot.model, kin.data, task.frame, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_array_equal(jac[3 * k:3 * k + 3], full[:3])
        for k, rtask in enumerate(rotations):
            j, e = np.empty((3, robot.nv)), np.empty(3)
            rtask.compute(kin, q, j, e)
            np.testing.assert_array_equal(rjac[3 * k:3 * k + 3], j)
            # the compiled rotation log is pinocchio.log3's formula, its sums in its own order (acos: far from 0, 1e-14)
            np.testing.assert_allclose(rerr[3 * k:3 * k + 3], e, rtol=0, atol=1e-13)


def test_live_views_follow_each_update(robot):
    rng = np.random.default_rng(4)
    kin = Kinematics(robot)
    frame = _keypoint_frames(robot)[-1]
    pos, rot, joint_jac = kin.translation(frame), kin.rotation(frame), kin.joint_jacobian()
    table = kin.frame_translations()
    assert table is not None and table.shape == (robot.model.nframes, 3)  # Pinocchio's layout: one strided view
    assert kin.frame_translations() is table
    for _ in range(3):
        q = robot.random_q(rng)
        kin.update(q)
        for f in range(robot.model.nframes):
            np.testing.assert_array_equal(table[f], kin.data.oMf[f].translation)
        p, r = robot.frame_placement(robot.model.frames[frame].name, q)
        np.testing.assert_allclose(pos, p, atol=1e-12)
        np.testing.assert_allclose(rot, r, atol=1e-12)
        np.testing.assert_array_equal(joint_jac, kin.data.J)


def test_support_mask_is_the_nonzero_columns(robot):
    kin = Kinematics(robot)
    kin.update(robot.random_q(np.random.default_rng(5)))
    for frame in _keypoint_frames(robot):
        nonzero = np.any(kin.frame_jacobian(frame) != 0.0, axis=0)
        mask = kin.support_mask(frame)
        assert not np.any(nonzero & ~mask)  # every moving column is in the mask
        assert mask[:6].all()  # the floating base moves every frame


def test_only_exact_frame_task_types_are_batched():
    class Shifted(FramePosition):
        pass

    assert batched(FramePosition(0)) and batched(FrameOrientation(0))
    assert not batched(Shifted(0))


class _PlainPosition(FramePosition):
    """A FramePosition the solver does not batch (its own :meth:`compute`, one Pinocchio call per task)."""


class _PlainOrientation(FrameOrientation):
    pass


def _retargeting_ik(robot, plain: bool):
    """A FrameIK laid out as riley's (keypoints + soles, sole and pelvis orientations, hard floor corners);
    ``plain``: its frame tasks replaced by the unbatched subclasses."""
    keypoints = [k for k in robot.description.frames if not k.endswith("_foot")]
    soles = [robot.keypoint_frame("left_foot"), robot.keypoint_frame("right_foot")]
    ik = FrameIK(robot, [robot.keypoint_frame(k) for k in keypoints] + soles,
                 [*soles, robot.keypoint_frame("pelvis")], robot.pose_q("stand"),
                 FrameIKConfig(damping=1e-2, velocity_limit=4.0))
    if plain:
        ik.points = [_PlainPosition(t.frame, softening=t.softening) for t in ik.points]
        ik.orientations = [_PlainOrientation(t.frame) for t in ik.orientations]
        ik.tasks = [*ik.points, *ik.orientations, *ik.tasks[-3:]]
    hx, hy = robot.description.feet.sole_size[0] / 2, robot.description.feet.sole_size[1] / 2
    corners = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    ik.set_floor_corners([(len(keypoints), corners), (len(keypoints) + 1, corners)])
    return ik, len(keypoints)


def test_frame_ik_sequence_equals_the_plain_task_path(robot):
    """40 frames of a retargeting-like problem (a wave of the limbs, one foot lifted half the time, a keypoint
    dropped out, joint and velocity bounds binding): the batched rows give the trajectory of the per-task path, to
    1e-7 rad (the batched orientation residuals are pinocchio's to an ulp, not bit for bit, and a touchdown's hard
    rows, softened by 1e-12, carry an ulp to ~1e-8 rad: frame 20 here)."""
    rng = np.random.default_rng(6)
    fast, p = _retargeting_ik(robot, plain=False)
    slow, _ = _retargeting_ik(robot, plain=True)
    assert fast.problem._groups and not slow.problem._groups  # the paths compared are the two different ones
    stand = robot.pose_q("stand")
    goal = robot.random_q(rng)
    goal[:7] = stand[:7]
    pos0, rot0 = fast.placements(stand)
    pos1, _ = fast.placements(goal)
    q_fast = q_slow = stand.copy()
    lift = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.04]])
    for t in range(40):
        a = 0.5 - 0.5 * np.cos(np.pi * t / 20)
        points = (1 - a) * pos0 + a * pos1
        points[p:] = pos0[p:] + (lift if t % 20 >= 10 else 0.0)  # the right foot up and forward, then down
        weights = np.r_[np.ones(p), 20.0, 20.0]
        weights[1] = 0.0 if 15 <= t < 25 else 1.0
        hard = np.r_[np.zeros(p, bool), True, t % 20 < 10]
        targets = FrameTargets(points, weights, rot0, [20.0, 20.0, 0.05], hard_points=hard,
                               hard_rotations=np.r_[hard[p:], False])
        it = 40 if t == 0 else 2
        q_fast = fast.solve(q_fast, targets, q_fast, dt=1e3 if t == 0 else 0.01, iterations=it)
        q_slow = slow.solve(q_slow, targets, q_slow, dt=1e3 if t == 0 else 0.01, iterations=it)
        np.testing.assert_allclose(q_fast, q_slow, rtol=0, atol=1e-7, err_msg=f"frame {t}")
    assert np.abs(q_fast - stand).max() > 0.1  # it moved


def test_floor_rows_equal_the_frame_jacobian_formula(robot):
    kin = Kinematics(robot)
    sole = robot.frame_id(robot.keypoint_frame("left_foot"))
    floor = FloorPoints(sole, [[0.05, 0.02, 0.0], [-0.04, -0.03, 0.0]])
    for seed in range(3):
        kin.update(robot.random_q(np.random.default_rng(seed)))
        rows, z = floor.rows(kin)
        m = kin.data.oMf[sole]
        r = floor.offsets @ m.rotation.T
        jac = kin.frame_jacobian(sole)
        np.testing.assert_array_equal(rows, jac[2][None] + r[:, 1:2] * jac[3][None] - r[:, 0:1] * jac[4][None])
        np.testing.assert_array_equal(z, m.translation[2] + r[:, 2])


def test_velocity_bounds_per_joint(robot):
    """One limit per joint bounds each joint by its own ``limit · dt``; one scalar is the same as it repeated."""
    limits = np.linspace(1.0, 3.0, robot.n)
    per_joint, scalar = VelocityBounds(robot, limits, dt=0.01), VelocityBounds(robot, 2.0, dt=0.01)
    q = robot.pose_q("stand")
    per_joint.reference = scalar.reference = q
    lo, hi = per_joint.box()
    np.testing.assert_allclose(hi - q[7:], limits * 0.01)
    np.testing.assert_allclose(q[7:] - lo, limits * 0.01)
    repeated = VelocityBounds(robot, np.full(robot.n, 2.0), dt=0.01)
    repeated.reference = q
    for a, b in zip(repeated.box(), scalar.box(), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="one per joint"):
        VelocityBounds(robot, limits[:-1])
    with pytest.raises(InputError, match="must be > 0"):
        VelocityBounds(robot, np.r_[limits[:-1], 0.0])
