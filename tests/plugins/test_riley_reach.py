"""Which keypoint targets a robot cannot reach (plugins/riley/reach.py, issue #19): the chains come from any robot's
kinematic tree, the classes are computed as defined, and on a real clip the report explains the keypoints that miss
the RMS target (the karate clip's misses)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from plugins.riley import POINT_WEIGHTS
from plugins.riley.quality import quality_report
from plugins.riley.reach import Kinematics, chains, limb_root, reach_report

from .test_riley_quality import _retarget, _short


def test_limb_roots_follow_the_keypoint_tree():
    assert limb_root("left_hand") == limb_root("left_elbow") == "left_shoulder"
    assert limb_root("right_ankle") == limb_root("right_knee") == "right_hip"
    assert limb_root("chest") == "chest" and limb_root("left_shoulder") == "left_shoulder"
    assert limb_root("pelvis") == "pelvis"


@pytest.mark.parametrize("robot_name", ["hoap2", "kid", "g1"])
def test_chains_come_from_the_robot(robot_name):
    robot = load_robot(robot_name)
    chain = chains(robot, list(POINT_WEIGHTS))
    q = robot.pose_q("stand")
    pos = {k: robot.frame_placement(robot.keypoint_frame(k), q)[0] for k in chain}
    for side in ("left", "right"):
        hand = chain[f"{side}_hand"]
        assert hand.root == f"{side}_shoulder" and len(hand.segments) == 2
        assert hand.segments[0] == pytest.approx(np.linalg.norm(pos[f"{side}_hand"] - pos[f"{side}_elbow"]))
        assert hand.length >= np.linalg.norm(pos[f"{side}_hand"] - pos[f"{side}_shoulder"]) - 1e-9
        arm = set(robot.joint_group_indices(f"{side}_arm"))
        leg = set(robot.joint_group_indices(f"{side}_leg"))
        assert arm & set(hand.joints) and not leg & set(hand.joints)
        # the ankle moves with the hip and knee joints, not with its own (their axes pass through it)
        ankle = chain[f"{side}_ankle"]
        assert ankle.root == f"{side}_hip" and set(ankle.joints) < leg
        assert len(ankle.joints) < len(leg)
        elbow = chain[f"{side}_elbow"]
        assert elbow.shortest == pytest.approx(elbow.length)  # one segment: the elbow is on a sphere
    assert chain["pelvis"].segments == () and chain["pelvis"].joints == () and chain["pelvis"].upstream is None
    assert chain["left_shoulder"].upstream == chain["left_hand"].upstream == "chest"
    # the pelvis is placed by the legs: each leg's joints, foot frame included; so are the keypoints riding on it
    # with no segment of their own (hips, chest, head, shoulders), and no keypoint with segments has a support
    legs = [set(robot.joint_group_indices("left_leg")), set(robot.joint_group_indices("right_leg"))]
    for k in ("pelvis", "left_hip", "right_hip", "chest", "head", "left_shoulder", "right_shoulder"):
        assert [set(leg) for leg in chain[k].support] == legs, k
    assert all(c.support == () for c in chain.values() if c.segments)
    assert chain["chest"].upstream == chain["right_hip"].upstream == "pelvis"


def test_classes_and_reachable_rms_as_defined():
    robot = load_robot("hoap2")
    kps = ["left_shoulder", "left_elbow", "left_hand"]
    chain = chains(robot, kps)
    n, target = 10, 0.015
    length = chain["left_elbow"].length
    reached = np.zeros((n, 3, 3))
    reached[:, 1] = [length, 0.0, 0.0]
    reached[:, 2] = [length, 0.0, -chain["left_hand"].segments[0]]
    targets = reached.copy()
    targets[5:, 1, 0] = length + 0.05  # 5 cm beyond the upper arm from where the shoulder is
    errors = np.linalg.norm(targets - reached, axis=-1)
    errors[:, 2] = 0.004 * np.arange(1, n + 1)
    forearm = sorted(set(chain["left_hand"].joints) - set(chain["left_elbow"].joints))[-1]  # moves the hand only
    joint_pos = np.tile((robot.lower + robot.upper) / 2, (n, 1))
    joint_pos[:2, forearm] = robot.upper[forearm]
    fast = np.zeros_like(joint_pos, bool)
    fast[9, forearm] = True
    rep = reach_report(kps, chain, targets, reached, errors, joint_pos, robot.lower, robot.upper, fast, target,
                       robot.joint_names)
    elbow, hand = rep["by_keypoint"]["left_elbow"], rep["by_keypoint"]["left_hand"]
    assert elbow["out_of_reach_share"] == 0.5 and elbow["out_of_reach_ranges"] == [[5, 9]]
    assert elbow["out_of_reach_max_m"] == pytest.approx(0.05)
    assert elbow["reachable_rms_m"] == 0.0 and elbow["off_explained"]["out_of_reach"] == 1.0
    assert hand["at_position_limit_share"] == 0.2 and elbow["at_position_limit_share"] == 0.0
    assert hand["reachable_rms_m"] == pytest.approx(np.sqrt(np.mean(errors[2:, 2] ** 2)))
    assert hand["too_fast_share"] == 0.1
    off = errors[:, 2] > target  # frames 3.. (0.016 m and up): 0..1 at a limit are not off, 9 is too fast
    assert hand["off_frames"] == int(off.sum())
    assert hand["off_explained"]["too_fast"] == pytest.approx(1 / off.sum())
    assert hand["off_explained"]["none"] == pytest.approx((off.sum() - 1) / off.sum())
    keep = np.ones((n, 3), bool)
    keep[5:, 1] = False
    keep[:2, 2] = False
    assert rep["reachable_rms_m"] == pytest.approx(np.sqrt(np.mean(errors[keep] ** 2)))
    assert rep["reachable_share"] == pytest.approx(keep.mean())
    split = rep["reachable_error"]  # no stance given: no flight; frame 9 too fast
    sq = np.where(keep, errors**2, 0.0)
    assert split["too_fast_frames"] == 1 and split["flight_frames"] == 0 and split["flight_share"] == 0.0
    assert split["too_fast_share"] == pytest.approx(sq[9].sum() / sq.sum())
    assert split["rms_m_neither"] == pytest.approx(np.sqrt(np.mean(errors[:9][keep[:9]] ** 2)))
    stance = np.zeros((2, n), bool)
    stance[0, :4] = True  # frames 4.. in flight
    split = reach_report(kps, chain, targets, reached, errors, joint_pos, robot.lower, robot.upper, fast, target,
                         robot.joint_names, stance=stance)["reachable_error"]
    assert split["flight_frames"] == 6 and split["flight_share"] == pytest.approx(sq[4:].sum() / sq.sum())
    assert split["rms_m_neither"] == pytest.approx(np.sqrt(np.mean(errors[:4][keep[:4]] ** 2)))


def test_a_limb_root_is_carried_off_by_the_keypoint_it_hangs_from():
    robot = load_robot("hoap2")
    kps = ["chest", "left_shoulder"]
    chain = chains(robot, kps)
    n = 8
    errors = np.full((n, 2), 0.03)
    errors[4:, 0] = 0.005  # the chest is on target from frame 4: the shoulder's miss there is its own
    pos = np.zeros((n, 2, 3))
    joint_pos = np.tile((robot.lower + robot.upper) / 2, (n, 1))
    rep = reach_report(kps, chain, pos, pos, errors, joint_pos, robot.lower, robot.upper,
                       np.zeros_like(joint_pos, bool), 0.015, robot.joint_names)
    shoulder = rep["by_keypoint"]["left_shoulder"]
    assert shoulder["upstream"] == "chest" and shoulder["off_frames"] == n
    assert shoulder["off_explained"]["carried"] == 0.5 and shoulder["off_explained"]["none"] == 0.5
    assert rep["by_keypoint"]["chest"]["off_explained"]["carried"] == 0.0  # the pelvis is not among the keypoints


def _posed(robot, joint: int, lowers: bool | None = None):
    """The stand pose, base at the origin, with the left-leg ``joint`` at one of its limits: where ``lowers`` is
    given, the one whose past-bound motion lowers the pelvis (True) or raises it (False) with the left sole fixed.
    Returns q and the sign (+1 at the upper limit, -1 at the lower)."""
    for value, sign in ((robot.upper[joint], 1.0), (robot.lower[joint], -1.0)):
        q = np.array(robot.pose_q("stand"), dtype=float)
        q[:7] = [0, 0, 0, 0, 0, 0, 1]
        q[7 + joint] = value
        if lowers is None or (_moved(robot, q, joint, ["pelvis"])[0][2] * sign < 0) == lowers:
            return q, sign
    raise AssertionError("no such limit")


def _moved(robot, q, joint: int, kps, by_base: bool = False, d: float = 1e-6) -> np.ndarray:
    """(P, 3) how each keypoint moves per unit of ``joint`` by finite differences: with the left sole fixed (the
    base placed again to hold it), or with the base fixed (``by_base``)."""
    import pinocchio as pin

    def at(qq):
        return np.array([robot.frame_placement(robot.keypoint_frame(k), qq)[0] for k in kps])

    q2 = q.copy()
    q2[7 + joint] += d
    if not by_base:
        sole = robot.keypoint_frame("left_foot")
        before, after = pin.SE3(*robot.frame_placement(sole, q)[::-1]), pin.SE3(*robot.frame_placement(sole, q2)[::-1])
        q2[:7] = pin.SE3ToXYZQUAT(before * after.inverse() * pin.XYZQUATToSE3(q2[:7]))
    return (at(q2) - at(q)) / d


def _report(robot, kps, q, offsets, stance=None, on_floor=None):
    """The reach report of ``len(offsets)`` frames of the pose ``q``, each keypoint's target ``offsets`` (T, P, 3)
    from where the robot puts it."""
    n = len(offsets)
    qs = np.tile(q, (n, 1))
    reached = np.repeat(np.array([[robot.frame_placement(robot.keypoint_frame(k), q)[0] for k in kps]]), n, axis=0)
    targets = reached + offsets
    joint_pos = qs[:, 7:]
    return reach_report(kps, chains(robot, kps), targets, reached, np.linalg.norm(offsets, axis=-1), joint_pos,
                        robot.lower, robot.upper, np.zeros_like(joint_pos, bool), 0.015, robot.joint_names,
                        stance=stance, on_floor=on_floor, kinematics=Kinematics(robot, qs))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def test_a_stance_leg_at_a_limit_excludes_a_keypoint_only_where_its_error_points_the_way_the_limit_blocks():
    """The left foot stands with a leg joint at its limit. The pelvis and a hip (rigid on it) are at a limit where
    their target lies the way the joint would have to go past its bound (finite differences, the sole held), not
    where it lies the other way; the chest, which the waist moves, is at a limit where its error is the blocked
    motion less what the waist makes, not where the waist alone could bring it there; the elbow never."""
    robot = load_robot("hoap2")
    kps = ["pelvis", "left_hip", "chest", "left_elbow"]
    leg = chains(robot, kps)["pelvis"].support[0]
    joint = leg[3]  # the knee: it moves the pelvis, the hips and the chest
    q, sign = _posed(robot, joint)
    blocked = sign * _moved(robot, q, joint, kps)
    waist = _moved(robot, q, chains(robot, kps)["chest"].joints[0], ["chest"], by_base=True)[0]
    waist = _unit(waist) * np.sign(waist @ blocked[2])  # the waist's motion, the blocked one's side of it
    across = _unit(blocked[2] - (blocked[2] @ _unit(waist)) * _unit(waist))  # what the waist cannot make
    n = 8
    offsets = np.zeros((n, 4, 3))
    offsets[:4, 0], offsets[4:, 0] = 0.03 * _unit(blocked[0]), -0.04 * _unit(blocked[0])
    offsets[:4, 1], offsets[4:, 1] = 0.02 * _unit(blocked[1]), -0.025 * _unit(blocked[1])
    offsets[:4, 2], offsets[4:, 2] = 0.02 * across, 0.025 * waist  # frames 4-7 farther off: the RMS tells which
    offsets[:, 3] = 0.02 * _unit(blocked[0])
    stance = np.zeros((2, n), bool)
    stance[0] = True
    rep = _report(robot, kps, q, offsets, stance=stance)
    by = rep["by_keypoint"]
    for k in ("pelvis", "left_hip", "chest"):
        assert by[k]["at_position_limit_share"] == 0.5 and by[k]["support_limit_share"]["support_stance"] == 0.5, k
        assert by[k]["limit_joints"] == {robot.joint_names[joint]: 1.0}, k
    assert by["left_elbow"]["at_position_limit_share"] == 0.0
    errors = np.linalg.norm(offsets, axis=-1)
    keep = np.ones((n, 4), bool)
    keep[:4, :3] = False
    assert rep["reachable_rms_m"] == pytest.approx(np.sqrt(np.mean(errors[keep] ** 2)))
    assert rep["reachable_rms_m_without"]["support_stance"] == pytest.approx(np.sqrt(np.mean(errors**2)))
    assert rep["class_frames"] == {"support_stance": 12, "support_floor": 0, "beyond_trunk": 0}
    # e6ca2b4: the pelvis at a limit in every stance frame, whatever the direction; no other keypoint
    assert rep["reachable_rms_m_e6ca2b4"] == pytest.approx(np.sqrt(np.mean(errors[:, 1:] ** 2)))
    flight = _report(robot, kps, q, offsets)  # no foot stands: no support
    assert flight["reachable_share"] == 1.0


def test_without_the_configurations_no_keypoint_is_at_a_limit_by_its_support():
    robot = load_robot("hoap2")
    kps = ["pelvis"]
    chain = chains(robot, kps)
    n = 4
    joint_pos = np.tile((robot.lower + robot.upper) / 2, (n, 1))
    joint_pos[:, chain["pelvis"].support[0][0]] = robot.lower[chain["pelvis"].support[0][0]]
    pos = np.zeros((n, 1, 3))
    rep = reach_report(kps, chain, pos + 0.02, pos, np.full((n, 1), 0.02 * np.sqrt(3)), joint_pos, robot.lower,
                       robot.upper, np.zeros_like(joint_pos, bool), 0.015, robot.joint_names,
                       stance=np.ones((2, n), bool))
    assert rep["reachable_share"] == 1.0 and rep["reachable_rms_m_e6ca2b4"] is None  # e6ca2b4 excluded all


def test_a_sole_on_the_floor_supports_a_keypoint_only_above_its_target():
    """No foot in stance, the left sole on the floor, a left-leg joint at the limit whose past-bound motion would
    lower the pelvis: the floor holds it up, so the pelvis is at a limit where it is above its target, not where it
    is below it, nor where its error is sideways (the floor holds the sole only from below); a stance would; with
    the joint at the limit that would raise it, never. The frames with a sole on the floor are not in flight."""
    robot = load_robot("hoap2")
    kps = ["pelvis"]
    joint = chains(robot, kps)["pelvis"].support[0][3]
    q, sign = _posed(robot, joint, lowers=True)
    blocked = sign * _moved(robot, q, joint, kps)[0]
    sideways = _unit(blocked - blocked[2] * np.array([0.0, 0.0, 1.0]))
    n = 9
    offsets = np.zeros((n, 1, 3))
    offsets[:3, 0, 2] = -0.02  # above its target
    offsets[3:6, 0, 2] = 0.02  # below it
    offsets[6:, 0] = 0.02 * sideways
    on_floor = np.zeros((2, n), bool)
    on_floor[0] = True
    rep = _report(robot, kps, q, offsets, stance=np.zeros((2, n), bool), on_floor=on_floor)
    pelvis = rep["by_keypoint"]["pelvis"]
    assert pelvis["at_position_limit_share"] == pytest.approx(3 / n)
    assert pelvis["support_limit_share"] == {"support_stance": 0.0, "support_floor": pytest.approx(3 / n)}
    assert rep["reachable_error"]["flight_frames"] == 0
    stood = _report(robot, kps, q, offsets, stance=on_floor)
    assert stood["by_keypoint"]["pelvis"]["support_limit_share"]["support_stance"] == pytest.approx(6 / n)  # up, side
    raises, _ = _posed(robot, joint, lowers=False)
    other = _report(robot, kps, raises, offsets, stance=np.zeros((2, n), bool), on_floor=on_floor)
    assert other["by_keypoint"]["pelvis"]["support_limit_share"]["support_floor"] == 0.0


def test_the_quality_report_finds_the_soles_on_the_floor_from_their_corners():
    """quality_report passes the soles whose lowest corner is on the floor (within FLOOR_TOL) to the reach report:
    a flat sole at z = 0, or one tilted onto an edge there, supports the pelvis held above its target; one a
    millimetre up does not."""
    robot = load_robot("hoap2")
    kps = ["pelvis"]
    chain = chains(robot, kps)
    joint = chain["pelvis"].support[0][3]
    q, _ = _posed(robot, joint, lowers=True)
    n = 6
    qs = np.tile(q, (n, 1))
    sole_pos = np.zeros((2, n, 3))
    sole_pos[:, :, 2] = 0.05  # both soles up ...
    sole_pos[0, :2, 2] = 0.0  # ... but the left one flat on the floor in frames 0-1
    sole_pos[0, 4, 2] = 0.001  # and a millimetre above it in frame 4
    sole_rot = np.tile(np.eye(3), (2, n, 1, 1))
    tilt = 0.3  # frame 2: tilted about x onto its edge, which touches the floor
    sole_rot[0, 2] = [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
    sole_pos[0, 2, 2] = np.sin(tilt) * robot.description.feet.sole_size[1] / 2
    reached = np.repeat(robot.frame_placement(robot.keypoint_frame("pelvis"), q)[0][None, None], n, axis=0)
    rep = quality_report(keypoints=kps, errors=np.full((n, 1), 0.03), joint_pos=qs[:, 7:],
                         joint_names=robot.joint_names, lower=robot.lower, upper=robot.upper, rate=100.0,
                         sole_pos=sole_pos, sole_rot=sole_rot, sole_size=robot.description.feet.sole_size,
                         stance=np.zeros((2, n), bool), chains=chain, keypoint_targets=reached - [0, 0, 0.03],
                         keypoint_positions=reached, kinematics=Kinematics(robot, qs))
    assert rep["penetration_max_mm"] == pytest.approx(0.0, abs=1e-9)
    assert rep["reach"]["by_keypoint"]["pelvis"]["at_position_limit_share"] == pytest.approx(0.5)  # frames 0-2
    assert rep["reach"]["reachable_error"]["flight_frames"] == 3


def test_flight_with_a_joint_at_a_limit_is_split_out():
    robot = load_robot("hoap2")
    kps = ["pelvis", "chest"]
    chain = chains(robot, kps)
    n = 8
    errors = np.full((n, 2), 0.01)
    errors[6:] = 0.05
    joint_pos = np.tile((robot.lower + robot.upper) / 2, (n, 1))
    arm = robot.joint_group_indices("left_arm")[0]  # moves neither keypoint: both stay reachable
    joint_pos[[1, 6], arm] = robot.lower[arm]
    stance = np.zeros((2, n), bool)
    stance[:, :4] = True  # frames 4-7 in flight; frame 6 with a joint at a limit, frame 1 on the ground
    pos = np.zeros((n, 2, 3))
    rep = reach_report(kps, chain, pos, pos, errors, joint_pos, robot.lower, robot.upper,
                       np.zeros_like(joint_pos, bool), 0.015, robot.joint_names, stance=stance)
    split = rep["reachable_error"]
    sq = errors**2
    assert rep["reachable_share"] == 1.0
    assert split["flight_frames"] == 4 and split["flight_at_limit_frames"] == 1
    assert split["flight_at_limit_share"] == pytest.approx(sq[6].sum() / sq.sum())
    assert split["flight_share"] == pytest.approx(sq[4:].sum() / sq.sum())


@pytest.fixture(scope="module")
def karate():
    """The karate clip's fastest stretch (strikes): short of the RMS target on HOAP-2."""
    return _retarget(_short("cmu_135_02_karate_empi.c3d", 600, 1200))


def test_out_of_reach_frames_are_frames_that_miss_the_target(karate):
    """The triangle inequality: a target farther outside the chain's shell than the RMS target cannot be met,
    so every out-of-reach frame is an off frame (wrong chain lengths or roots would break this)."""
    report = karate.report
    n = karate.n_frames
    seen = 0
    for kp, e in report["reach"]["by_keypoint"].items():
        far = round(e["out_of_reach_share"] * n)
        seen += far
        assert far <= e["off_frames"] + 1e-9, kp
        assert e["off_explained"]["out_of_reach"] * e["off_frames"] == pytest.approx(far), kp
        parts = e["off_explained"]
        if e["off_frames"]:
            assert sum(parts.values()) == pytest.approx(1.0)
    assert seen > 0  # the strikes reach beyond the arms from where the shoulders are


def test_a_clip_short_of_the_target_gets_its_reachable_rms_and_the_reasons(karate):
    report = karate.report
    assert report["keypoint_rms_m"] > 0.015
    reach = report["reach"]
    assert 0 < reach["reachable_share"] < 1
    assert report["targets"]["reachable_keypoint_rms_m"]["value"] == reach["reachable_rms_m"]
    worst = max(reach["by_keypoint"].items(), key=lambda kv: kv[1]["rms_m"])
    note = next(n for n in report["notes"] if n.startswith(f"{worst[0]} is not reached"))
    assert "out of reach" in note and "position limit" in note and "over its reachable frames" in note


def test_a_clip_within_the_target_has_no_keypoint_notes():
    report = _retarget(_short("cmu_12_01_walk.bvh", 120)).report
    assert report["keypoint_rms_m"] <= 0.015
    assert not any("is not reached" in n for n in report["notes"])


def test_the_reachable_error_is_split_by_speed_and_flight_on_a_real_clip(karate):
    """The karate strikes: most of the reachable frames' squared error is where a joint is at the velocity bound;
    the report names it, and over the rest the RMS is lower."""
    reach = karate.report["reach"]
    split = reach["reachable_error"]
    assert split["too_fast_frames"] > 0 and 0.5 < split["too_fast_share"] <= 1.0
    assert split["rms_m_neither"] < reach["reachable_rms_m"]
    named = [n for n in karate.report["notes"] if n.startswith("the RMS over the reachable frames")]
    assert len(named) == (reach["reachable_rms_m"] > 0.015) == 1  # the strikes at time scale 1 miss it
    if named:
        assert f"{split['too_fast_share']:.0%} of its squared error" in named[0]
        old = reach["reachable_rms_m_e6ca2b4"]  # beside it, the RMS with the classes of e6ca2b4 only
        assert f"{old * 100:.2f} cm with the classes of e6ca2b4 only" in named[0]
        assert f"support_stance {reach['reachable_rms_m_without']['support_stance'] * 100:.2f} cm" in named[0]
