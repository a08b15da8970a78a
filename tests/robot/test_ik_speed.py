"""The retargeting solver's fast paths (issue #24) against the plain ones they replace: the batched frame rows
(:mod:`pipeline.robot.ik.frame_rows`) against Pinocchio's own frame Jacobians and each task's
:meth:`~pipeline.robot.ik.tasks.Task.compute`, on HOAP-2 and G1 at random configurations."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot import load_robot
from pipeline.robot.ik import FrameOrientation, FramePosition, Kinematics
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
            np.testing.assert_array_equal(rerr[3 * k:3 * k + 3], e)


def test_live_views_follow_each_update(robot):
    rng = np.random.default_rng(4)
    kin = Kinematics(robot)
    frame = _keypoint_frames(robot)[-1]
    pos, rot, joint_jac = kin.translation(frame), kin.rotation(frame), kin.joint_jacobian()
    for _ in range(3):
        q = robot.random_q(rng)
        kin.update(q)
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
