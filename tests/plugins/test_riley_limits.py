"""The human's angle of a robot joint (plugins/riley/limits.py, issue #19): a joint moved alone is measured exactly
on every robot, the breakdown counts real limits and artefacts as defined, and the limb-reach correction
(plugins/riley/limb_reach.py) keeps the human's distance from the robot's limb root."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from plugins.riley import POINT_WEIGHTS
from plugins.riley.limb_reach import LimbReach
from plugins.riley.limits import HUMAN_TOL, human_and_world_angles, human_joint_angles, limit_breakdown, limit_notes
from plugins.riley.reach import FEET, chains


def _keypoints(robot, q, feet=()):
    kps = [k for k in POINT_WEIGHTS if k in robot.description.frames] + list(feet)
    return kps, np.array([robot.frame_placement(robot.keypoint_frame(k), q)[0] for k in kps])


@pytest.mark.parametrize("robot_name", ["hoap2", "kid", "g1"])
def test_a_joint_moved_alone_is_measured_exactly(robot_name):
    """The targets are the robot's keypoints with one joint turned by ``delta`` (past its limit or not): the
    human's angle of that joint is the robot's plus ``delta``, for every joint that moves a keypoint (the soles
    too, as riley passes them: the ankles')."""
    robot = load_robot(robot_name)
    rng = np.random.default_rng(0)
    kps = [k for k in POINT_WEIGHTS if k in robot.description.frames] + list(FEET)
    chs = chains(robot, kps)
    moving = sorted({j for c in chs.values() for j in c.joints})
    assert len(moving) == robot.n or robot_name == "g1"  # G1: its wrists move no keypoint
    stand = robot.pose_q("stand")
    measured = 0
    for j in moving:
        q = stand.copy()
        mid = (np.clip(robot.lower, -1.0, 1.0) + np.clip(robot.upper, -1.0, 1.0)) / 2
        q[7:] = stand[7:] + 0.3 * (mid - stand[7:])  # off the stand pose, inside the range
        q[7 + j] = robot.upper[j] if j % 2 else robot.lower[j]  # at a limit
        delta = float(rng.uniform(0.1, 0.4)) * (1 if j % 2 else -1)  # beyond it
        moved = q.copy()
        moved[7 + j] += delta
        _, reached = _keypoints(robot, q, FEET)
        _, targets = _keypoints(robot, moved, FEET)
        human = human_joint_angles(robot, q[None], kps, targets[None], reached[None], chs, [j])
        if np.isnan(human[0, 0]):
            continue  # its downstream keypoints lie near its axis in this pose (a yaw joint's, the elbow straight)
        measured += 1
        assert human[0, 0] == pytest.approx(q[7 + j] + delta, abs=1e-6), robot.joint_names[j]
    assert measured >= len(moving) - 4


def test_a_joint_that_moves_no_keypoint_has_no_human_angle():
    robot = load_robot("hoap2")
    kps, reached = _keypoints(robot, robot.pose_q("stand"))
    chs = chains(robot, kps)
    moving = {j for c in chs.values() for j in c.joints}
    still = [j for j in range(robot.n) if j not in moving]
    assert still  # the ankles: no keypoint below them but the soles, left out here
    human = human_joint_angles(robot, robot.pose_q("stand")[None], kps, reached[None], reached[None], chs, still)
    assert np.isnan(human).all()


def test_breakdown_counts_real_limits_and_artefacts():
    lower, upper = np.array([-1.0]), np.array([1.0])
    joint_pos = np.array([[1.0], [1.0], [1.0], [1.0], [0.0], [-1.0], [-1.0], [0.5]])
    human = np.array([[1.3], [1.0 - HUMAN_TOL / 2], [0.7], [np.nan], [1.5], [-0.2], [-1.2], [0.5]])
    out = limit_breakdown(joint_pos, lower, upper, human, [0], ["j"])["j"]
    assert out["at_limit"] == pytest.approx(6 / 8)
    assert out["human_beyond"] == pytest.approx(3 / 6)  # 1.3, 1 - tol / 2 (within the tolerance), -1.2
    assert out["human_inside"] == pytest.approx(2 / 6)  # 0.7 at the upper limit, -0.2 at the lower
    assert out["unknown"] == pytest.approx(1 / 6)
    assert out["human_beyond_range"] == pytest.approx(4 / 8)  # the frame at 0 with the human at 1.5 too
    assert out["artefact_frames"] == 2
    assert out["artefact_depth_rad"] == pytest.approx(0.55)  # 0.3 and 0.8 inside: their median
    note = limit_notes({"j": out})
    assert len(note) == 1 and "50% human beyond it" in note[0] and "33% human inside" in note[0]
    assert limit_notes({"j": {**out, "at_limit": 0.05}}) == []


def test_limb_reach_keeps_the_human_distance_from_the_robot_root():
    robot = load_robot("hoap2")
    kps, stand = _keypoints(robot, robot.pose_q("stand"))
    chs = chains(robot, kps)
    rng = np.random.default_rng(1)
    targets = stand[None] + rng.normal(0, 0.03, (5, len(kps), 3))
    limbs = LimbReach(kps, chs, targets)
    corrected = sorted(kps[i] for i in limbs.ends)
    assert corrected == sorted(f"{s}_{p}" for s in ("left", "right") for p in ("elbow", "hand"))
    reached = stand + rng.normal(0, 0.03, stand.shape)
    points = np.concatenate([targets[2], np.ones((2, 3))])  # the soles' targets after the keypoints: kept
    out = limbs.adjust(2, points, reached)
    for end, root in zip(limbs.ends, limbs.roots, strict=True):
        human = np.linalg.norm(targets[2, end] - targets[2, root])
        assert np.linalg.norm(out[end] - reached[root]) == pytest.approx(human)
        before, after = points[end] - reached[root], out[end] - reached[root]
        assert np.dot(before, after) / np.linalg.norm(before) / np.linalg.norm(after) == pytest.approx(1.0)
    untouched = [i for i in range(len(points)) if i not in set(limbs.ends)]
    assert np.array_equal(out[untouched], points[untouched])
    assert limbs.adjust(2, points, None) is points


def test_upstream_beyond_is_a_limit_of_the_robot_not_an_artefact():
    """A frame at the upper limit with the human's own angle inside but the world angle past it (the robot's
    trunk leaves the arm where only this joint past its limit reaches the hand) counts as upstream_beyond."""
    lower, upper = np.array([-1.0]), np.array([1.0])
    joint_pos = np.array([[1.0], [1.0], [1.0], [0.0]])
    own = np.array([[0.5], [0.5], [1.2], [0.0]])
    world = np.array([[1.2], [0.5], [0.5], [np.nan]])
    out = limit_breakdown(joint_pos, lower, upper, own, [0], ["j"], world)["j"]
    assert out["human_beyond"] == pytest.approx(1 / 3)
    assert out["upstream_beyond"] == pytest.approx(1 / 3)
    assert out["human_inside"] == pytest.approx(1 / 3) and out["artefact_frames"] == 1
    assert "beyond it from where the robot's upstream joints leave the limb" in limit_notes({"j": out})[0]


def test_the_world_angle_sees_the_parent_segment_turned():
    """The human's parent segment (the upper arm) turned with the whole arm: the own angle of the elbow is the
    robot's (the human bends it as the robot does), the world angle follows the turn where it is about the axis."""
    robot = load_robot("hoap2")
    kps = [k for k in POINT_WEIGHTS if k in robot.description.frames] + list(FEET)
    chs = chains(robot, kps)
    stand = robot.pose_q("stand")
    arm = [j for j in range(robot.n) if chs["left_hand"].joints and j in chs["left_hand"].joints
           and j not in chs["left_elbow"].joints]
    assert len(arm) == 2  # the shoulder's yaw (its axis runs through the elbow) and the elbow, the deeper
    elbow = max(arm)
    shoulder = [j for j in chs["left_elbow"].joints if j not in chs["chest"].joints]
    q = stand.copy()
    q[7 + elbow] = (robot.lower[elbow] + robot.upper[elbow]) / 2
    turned = q.copy()
    for j in shoulder:
        turned[7 + j] += 0.2
    _, reached = _keypoints(robot, q, FEET)
    _, targets = _keypoints(robot, turned, FEET)
    own = human_joint_angles(robot, q[None], kps, targets[None], reached[None], chs, [elbow])
    world = human_joint_angles(robot, q[None], kps, targets[None], reached[None], chs, [elbow], align=False)
    assert own[0, 0] == pytest.approx(q[7 + elbow], abs=0.05)
    assert abs(world[0, 0] - q[7 + elbow]) > 0.05


def test_one_pass_gives_both_angles_as_two():
    robot = load_robot("hoap2")
    rng = np.random.default_rng(2)
    kps = [k for k in POINT_WEIGHTS if k in robot.description.frames] + list(FEET)
    chs = chains(robot, kps)
    qs = np.array([robot.random_q(rng) for _ in range(6)])
    reached = np.array([_keypoints(robot, q, FEET)[1] for q in qs])
    targets = reached + rng.normal(0, 0.02, reached.shape)
    joints = list(range(robot.n))
    own, world = human_and_world_angles(robot, qs, kps, targets, reached, chs, joints)
    assert np.array_equal(own, human_joint_angles(robot, qs, kps, targets, reached, chs, joints), equal_nan=True)
    assert np.array_equal(world, human_joint_angles(robot, qs, kps, targets, reached, chs, joints, align=False),
                          equal_nan=True)
    assert np.isfinite(own).sum() >= own.size // 2 and not np.array_equal(own, world, equal_nan=True)


def test_limb_reach_compiled_adjust_is_numpys_arithmetic_bit_for_bit():
    """The compiled correction (issue #24: about 30 µs of NumPy per frame before) gives NumPy's numbers exactly,
    share 0.5 and 1, a target at its root left alone: riley's retargets do not move by it (checked on every shared
    clip with benchmarks/retarget_speed --equality-only)."""
    robot = load_robot("hoap2")
    kps, stand = _keypoints(robot, robot.pose_q("stand"))
    chs = chains(robot, kps)
    rng = np.random.default_rng(2)
    targets = stand[None] + rng.normal(0, 0.05, (40, len(kps), 3))
    for share in (0.5, 1.0):
        limbs = LimbReach(kps, chs, targets, share)
        for t in range(40):
            reached = stand + rng.normal(0, 0.05, stand.shape)
            points = np.concatenate([targets[t], rng.normal(0, 0.1, (2, 3))])
            if t == 0:
                points[limbs.ends[0]] = reached[limbs.roots[0]]  # at its root: no direction, kept
            root = reached[limbs.roots]
            offset = points[limbs.ends] - root
            dist = np.linalg.norm(offset, axis=-1)
            ok = dist > 1e-6
            scale = np.where(ok, 1.0 + share * (limbs.reach[t] / np.where(ok, dist, 1.0) - 1.0), 1.0)
            expected = np.array(points)
            expected[limbs.ends] = root + offset * scale[:, None]
            assert np.array_equal(limbs.adjust(t, points, reached), expected)


@pytest.mark.parametrize("robot_name", ["hoap2", "kid", "g1"])
def test_joint_axes_from_the_frame_tables_are_the_joint_jacobians_columns(robot_name):
    """The human-angle pass reads the joints' world origins and axes from the frames' strided tables (one gather per
    frame); they are the joint Jacobians' angular columns and the joints' placements bit for bit."""
    import pinocchio as pin

    from plugins.riley.limits import _joint_axes

    robot = load_robot(robot_name)
    model = robot.model
    low, high = np.maximum(model.lowerPositionLimit, -3.0), np.minimum(model.upperPositionLimit, 3.0)
    np.random.seed(3)
    pin.seed(3)
    qs = np.array([pin.randomConfiguration(model, low, high) for _ in range(20)])
    ids = list(range(2, model.njoints))
    origin, axis = _joint_axes(robot, qs, ids, pin)
    data = model.createData()
    cols = [model.joints[i].idx_v for i in ids]
    for t, q in enumerate(qs):
        pin.computeJointJacobians(model, data, q)
        assert np.array_equal(origin[t], np.array([data.oMi[i].translation for i in ids]))
        assert np.array_equal(axis[t], data.J[3:, cols].T)
