"""The best the robot's trunk can do for the human's (plugins/riley/trunk.py, issue #19): a robot's own trunk pose is
fitted exactly wherever its pelvis is; a trunk twisted against the hips is left off on HOAP-2 (no trunk yaw) and
fitted on the kid robot (waist yaw); the fit is the least-squares best over the trunk joints' range; the reach
report classes and excludes only the keypoints the fit leaves beyond the target."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from plugins.riley import POINT_WEIGHTS
from plugins.riley.reach import chains, reach_notes, reach_report
from plugins.riley.trunk import trunk_fit, trunk_model, twist_angle


def _model(name: str):
    robot = load_robot(name)
    kps = list(POINT_WEIGHTS)
    chain = chains(robot, kps)
    return robot, kps, chain, trunk_model(robot, kps, chain)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _robot_trunk(robot, model, values: np.ndarray) -> np.ndarray:
    """(G, 3) the trunk keypoints of ``robot`` with its trunk joints at ``values``, its base at the origin."""
    q = np.array(robot.pose_q("stand"), dtype=float)
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    q[[7 + j for j in model.joints]] = values
    return np.array([robot.frame_placement(robot.keypoint_frame(k), q)[0] for k in model.keypoints])


@pytest.mark.parametrize("name", ["hoap2", "kid"])
def test_the_trunk_is_the_limb_roots_and_the_joints_that_move_them(name):
    robot, _, chain, model = _model(name)
    assert model.keypoints == ("pelvis", "left_hip", "right_hip", "chest", "head", "left_shoulder", "right_shoulder")
    assert set(model.joints) == set(robot.joint_group_indices("waist"))
    assert all(not chain[k].segments for k in model.keypoints)
    assert 0 < model.resolution < (0.002 if name == "hoap2" else 0.03)  # [m] the fine grid (the kid's: 2 joints)


def test_a_trunk_with_too_many_joints_is_not_fitted():
    robot = load_robot("g1")  # its hip and shoulder keypoints sit behind a hip or a shoulder joint
    assert trunk_model(robot, list(POINT_WEIGHTS), chains(robot, list(POINT_WEIGHTS))) is None


@pytest.mark.parametrize("name", ["hoap2", "kid"])
def test_the_robots_own_trunk_poses_are_fitted_wherever_its_pelvis_is(name):
    robot, _, _, model = _model(name)
    rng = np.random.default_rng(0)
    low, high = robot.lower[list(model.joints)], robot.upper[list(model.joints)]
    targets = []
    for _ in range(6):
        pose = _robot_trunk(robot, model, rng.uniform(low, high))
        turn = _rotation(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
        targets.append(pose @ turn.T + rng.normal(size=3))
    res = trunk_fit(model, np.array(targets), np.ones(6, bool))
    assert np.all(res <= model.resolution)


def test_frames_not_asked_for_are_not_fitted():
    robot, _, _, model = _model("hoap2")
    pose = _robot_trunk(robot, model, np.zeros(len(model.joints)))
    res = trunk_fit(model, np.stack([pose, pose]), np.array([True, False]))
    assert np.all(np.isfinite(res[0])) and np.all(np.isnan(res[1]))


def _twisted(robot, model, angle: float) -> np.ndarray:
    """The robot's stand trunk with the chest, head and shoulders turned by ``angle`` about the pelvis-chest axis."""
    pose = _robot_trunk(robot, model, robot.pose_q("stand")[[7 + j for j in model.joints]])
    axis = pose[model.keypoints.index("chest")] - pose[0]
    upper = [model.keypoints.index(k) for k in ("chest", "head", "left_shoulder", "right_shoulder")]
    pose[upper] = (pose[upper] - pose[0]) @ _rotation(axis, angle).T + pose[0]
    return pose


def test_a_trunk_twist_is_out_of_reach_without_trunk_yaw_and_fitted_with_it():
    hoap2, _, _, stiff = _model("hoap2")
    kid, _, _, turning = _model("kid")
    assert stiff.twist_range_deg == (0.0, 0.0)
    assert turning.twist_range_deg is not None and turning.twist_range_deg[0] < -30 < 30 < turning.twist_range_deg[1]
    angle = np.radians(30)
    for robot, model in ((hoap2, stiff), (kid, turning)):
        pose = _twisted(robot, model, angle)
        assert np.degrees(twist_angle(pose, model.keypoints)) == pytest.approx(30.0)
    res_stiff = trunk_fit(stiff, _twisted(hoap2, stiff, angle)[None], np.ones(1, bool))[0]
    res_turn = trunk_fit(turning, _twisted(kid, turning, angle)[None], np.ones(1, bool))[0]
    # HOAP-2: the best fit turns the pelvis most of the way, leaving the hips (the shorter lever) centimetres off
    hips = [stiff.keypoints.index(k) for k in ("left_hip", "right_hip")]
    shoulders = [stiff.keypoints.index(k) for k in ("left_shoulder", "right_shoulder")]
    assert np.all(res_stiff[hips] - stiff.resolution > 0.015) and np.all(res_stiff[shoulders] > 0.005)
    assert np.all(res_turn < 0.002)  # the kid's waist yaw takes it (to its grid's step)


def test_the_fit_is_the_least_squares_best_over_the_joints_range():
    """No trunk-joint value (a dense sweep, each with its best rigid placement) fits better than the fit, less the
    grid's resolution; the fit is no worse than the sweep's best plus it."""
    robot, _, _, model = _model("hoap2")
    target = _twisted(robot, model, np.radians(20))
    target[model.keypoints.index("head")] += [0.01, 0.0, -0.02]  # a head not where the robot's is
    fit = trunk_fit(model, target[None], np.ones(1, bool))[0]
    j = model.joints[0]
    best = np.inf
    for value in np.linspace(robot.lower[j], robot.upper[j], 401):
        pose = _robot_trunk(robot, model, np.array([value]))
        src, dst = pose - pose.mean(0), target - target.mean(0)
        u, _, vt = np.linalg.svd(src.T @ dst)
        d = np.sign(np.linalg.det(u @ vt))
        turn = u @ np.diag([1, 1, d]) @ vt
        best = min(best, float(np.sum((src @ turn - dst) ** 2)))
    total = float(np.sum(fit**2))
    assert np.sqrt(best) - model.resolution <= np.sqrt(total) <= np.sqrt(best) + model.resolution


def test_the_reach_report_classes_only_the_keypoints_the_trunk_leaves_off():
    robot, _, chain, model = _model("hoap2")
    keys = list(model.keypoints)
    n = 6
    sub = {k: chain[k] for k in keys}
    targets = np.repeat(_twisted(robot, model, np.radians(30))[None], n, axis=0)
    targets[:3] = _twisted(robot, model, 0.0)  # frames 0-2 not twisted
    reached = np.repeat(_twisted(robot, model, 0.0)[None], n, axis=0)  # the robot keeps its trunk straight
    errors = np.linalg.norm(targets - reached, axis=-1)
    joint_pos = np.tile((robot.lower + robot.upper) / 2, (n, 1))
    args = (keys, sub, targets, reached, errors, joint_pos, robot.lower, robot.upper,
            np.zeros_like(joint_pos, bool), 0.015, robot.joint_names)
    plain = reach_report(*args)
    rep = reach_report(*args, trunk=model)
    assert plain["trunk"] is None and plain["reachable_share"] == 1.0
    fit = trunk_fit(model, targets, np.ones(n, bool))
    beyond = (fit - model.resolution) > 0.015
    assert beyond[3:].any() and not beyond[:3].any()
    for i, k in enumerate(keys):
        entry = rep["by_keypoint"][k]
        assert entry["beyond_trunk_share"] == pytest.approx(beyond[:, i].mean()), k
        off = errors[:, i] > 0.015
        if off.any():
            assert entry["off_explained"]["beyond_trunk"] == pytest.approx((off & beyond[:, i]).sum() / off.sum())
    assert rep["reachable_rms_m"] == pytest.approx(np.sqrt(np.mean(errors[~beyond] ** 2)))
    assert rep["trunk"]["frames_beyond"] == int(beyond.any(axis=1).sum())
    assert rep["trunk"]["joints"] == [robot.joint_names[j] for j in model.joints]
    assert rep["trunk"]["human_twist_deg"]["median_beyond"] == pytest.approx(30.0)
    assert rep["trunk"]["robot_twist_range_deg"] == (0.0, 0.0)
    notes = reach_notes(rep, 0.015)
    # the robot kept its trunk straight: its shoulders are off, but its trunk could turn to within the target
    shoulder = next(n for n in notes if n.startswith("left_shoulder is not reached"))
    assert "0% beyond the trunk" in shoulder and "where the retarget puts the pelvis" in shoulder
    assert rep["by_keypoint"]["left_shoulder"]["trunk_fit_rms_m"] <= 0.015
    twist = f"twist {rep['trunk']['human_twist_deg']['median']:.0f}° (median"  # half the frames 30°, half 0°
    assert any(n.startswith("the robot's trunk (waist_pitch) fitted") and twist in n for n in notes)
    within = reach_report(keys, sub, reached, reached, np.zeros((n, len(keys))), *args[5:], trunk=model)
    assert within["trunk"]["fitted_frames"] == 0  # fitted on every report, but only where a keypoint is off
    assert within["reachable_rms_m_without"]["beyond_trunk"] == within["reachable_rms_m"] == 0.0
    assert rep["reachable_rms_m_without"]["beyond_trunk"] == pytest.approx(np.sqrt(np.mean(errors**2)))
    assert rep["class_frames"]["beyond_trunk"] == int(beyond.sum())


def test_a_retarget_fits_the_trunk_only_where_it_passes_the_feasibility_checks():
    """At time scale 1 the jump's stretch needs a larger one (not where the targets are judged): no fit; the
    search's output, at the time scale it reports, is fitted where its reachable RMS misses."""
    from .test_riley_quality import _retarget, _short

    motion = _short("cmu_85_02_jumptwist.c3d", 360, 360)
    first = _retarget(motion)
    assert first.report["feasible"] is False and first.report["reach"]["reachable_rms_m"] > 0.015
    assert first.report["reach"]["trunk"] is None
    found = _retarget(motion, time_scale=0.0)
    assert found.report["feasible"] is True
    trunk = found.report["reach"]["trunk"]
    assert trunk is not None and trunk["fitted_frames"] > 0 and trunk["joints"] == ["waist_pitch"]
    assert any(n.startswith("the robot's trunk (waist_pitch) fitted") for n in found.report["notes"])


def test_the_benchmarks_trunk_fit_is_no_worse_than_the_retargets_trunk():
    """benchmarks/retarget_quality's trunk fit on a karate stretch: the robot's retargeted trunk is one pose of the
    robot's trunk, so the free fit's residual over the trunk keypoints is no larger (to the grid's resolution)."""
    from benchmarks.retarget_quality import trunk_fit_cm

    from .test_riley_quality import _retarget, _short

    motion = _short("cmu_135_02_karate_empi.c3d", 200, 600)
    traj = _retarget(motion)
    out = trunk_fit_cm(motion, traj.report, "hoap2")
    model = _model("hoap2")[3]
    assert out is not None and list(out["fit_rms_cm"]) == list(model.keypoints)
    fit = np.sqrt(sum(v**2 for v in out["fit_rms_cm"].values()))
    retarget = np.sqrt(sum(v**2 for v in out["retarget_rms_cm"].values()))
    assert 0 < fit <= retarget + model.resolution * 100 + 0.01  # cm, the figures rounded to 0.01
    assert out["robot_twist_range_deg"] == (0.0, 0.0) and out["human_twist_deg"][0] > 0
