"""balance = "footsteps": footstep extraction, Kajita preview control, whole-body IK, and the walks in MuJoCo."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pinocchio as pin
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.control.preview import PreviewController
from pipeline.control.walk_ik import WalkIK
from pipeline.errors import InputError
from pipeline.planning.footstep_plan import plan_footsteps
from pipeline.planning.footsteps import extract_footsteps, sole_poses
from pipeline.robot import load_robot
from pipeline.robot.gait_metrics import touchdowns
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.mujoco_execute import FootstepConfig, MujocoExecutor, MujocoExecutorConfig


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _height_touchdowns(robot, traj: RobotTrajectory) -> int:
    """Independent count: touch-downs of the sole heights alone (below 2 mm after >= 0.1 s above)."""
    pos, _ = sole_poses(robot, traj)
    return touchdowns(pos[..., 2] < 0.002, traj.rate)


@pytest.mark.parametrize(("clip", "stances", "steps"), [("pig_walk", 8, 6), ("bvh_walk", 8, 7)])
def test_footsteps_of_the_retargeted_walks_count_and_alternate(walks, robot, clip, stances, steps):
    traj = walks[clip]
    found = extract_footsteps(robot, traj)
    assert len(found) == stances
    sides = [f.side for f in found]
    assert all(a != b for a, b in itertools.pairwise(sides))  # left and right alternate
    # every stance but those cut by the clip's ends starts with a touch-down the sole heights also show
    assert sum(f.start > 0.05 for f in found) == _height_touchdowns(robot, traj) == steps
    pos, _ = sole_poses(robot, traj)
    for f in found:
        k = round((f.start + f.end) / 2 * traj.rate)
        assert np.linalg.norm(pos[k, f.side, :2] - [f.x, f.y]) < 0.01  # the foot stands where the step says
        assert pos[k, f.side, 2] < 0.002


def test_footsteps_need_both_soles_on_the_ground(walks, robot):
    traj = walks["pig_walk"]
    lifted = dataclasses.replace(traj, base_pos=np.add(traj.base_pos, [0.0, 0.0, 0.05]))
    with pytest.raises(InputError, match=r"no stance of the left sole .* play it with balance = \"off\""):
        extract_footsteps(robot, lifted)


def test_preview_control_tracks_the_reference_through_the_cart_table_model():
    dt, height = 0.01, 0.25
    controller = PreviewController(dt, height)
    t = np.arange(0.0, 6.0, dt)
    # a walk-like reference: rest, 8 steps of 0.4 s single support at ±4 cm, 0.1 s linear double supports
    knots_t, knots_y = [0.0, 1.0], [0.0, 0.0]
    for k in range(8):
        side = 0.04 * (1 if k % 2 == 0 else -1)
        knots_t += [1.1 + 0.5 * k, 1.5 + 0.5 * k]
        knots_y += [side, side]
    knots_t += [5.1, 6.0]
    knots_y += [0.0, 0.0]
    ref = np.stack([0.3 + 0.05 * np.interp(t, [0.0, 1.0, 5.1, 6.0], [0.0, 0.0, 4.1, 4.1]) / 4.1 * 0.2 / 0.05,
                    np.interp(t, knots_t, knots_y)], axis=1)  # forward 0.2 m from x = 0.3 m (far from the origin)
    result = controller.track(ref)
    # the output is the cart-table ZMP of the CoM, recomputed here by central differences
    acc = (result.com[2:] - 2 * result.com[1:-1] + result.com[:-2]) / dt**2
    cart = result.com[1:-1] - height / GRAVITY * acc
    # central differences of the piecewise-cubic CoM differ from its acceleration by z_c/g · Δu · dt / 6
    np.testing.assert_allclose(cart, result.zmp[1:-1], atol=5e-4)  # measured 0.24 mm
    err = np.linalg.norm(result.zmp - ref, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.002  # m; measured 1.0 mm
    assert err.max() < 0.01  # m, at the kinks of the reference; measured 5.4 mm
    assert np.linalg.norm(result.com[-1] - ref[-1]) < 0.002 and np.abs(result.com_vel[-1]).max() < 0.01


def test_walk_ik_reaches_soles_com_and_base_orientation(robot):
    ik = WalkIK(robot)
    stand = robot.pose_q("stand")
    left = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.2), np.array([0.01, 0.05, 0.0]))
    right = pin.SE3(np.eye(3), np.array([-0.03, -0.04, 0.02]))
    com = np.array([-0.01, 0.03, 0.25])
    result = ik.solve(stand, [left, right], com, pin.rpy.rpyToMatrix(0.0, 0.0, 0.1), iterations=60)
    assert result.sole_error < 1e-9 and result.com_error < 1e-9
    for frame, goal in (("l_sole", left), ("r_sole", right)):
        pos, rot = robot.frame_placement(frame, result.q)
        np.testing.assert_allclose(pos, goal.translation, atol=1e-9)
        np.testing.assert_allclose(rot, goal.rotation, atol=1e-9)
    np.testing.assert_allclose(robot.com(result.q), com, atol=1e-9)
    np.testing.assert_array_equal(result.q[7 + 12:], stand[7 + 12:])  # waist and arms kept


def test_footstep_plan_is_consistent(walks, robot):
    plan = plan_footsteps(robot, walks["bvh_walk"], lead_in=1.0, step_scale=0.5)
    traj = plan.trajectory
    stats = plan.stats
    assert stats["ik_sole_error_max"] < 1e-8 and stats["ik_com_error_max_m"] < 1e-8
    assert stats["steps"] == 6 and stats["step_sides"] == [0, 1, 0, 1, 0, 1]
    com = np.array([robot.com(robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
                    for t in range(traj.n_frames)])
    np.testing.assert_allclose(com, plan.com, atol=1e-8)
    assert np.ptp(com[:, 2]) < 1e-8  # constant CoM height
    assert stats["preview_zmp_error_rms_m"] < 0.003  # measured 1.3 mm
    pos, _ = sole_poses(robot, traj)
    stance = plan.gait.contacts
    assert np.all(np.abs(pos[..., 2][stance]) < 1e-8)  # stance soles on the ground, swing soles up to clearance
    assert pos[..., 2].max() == pytest.approx(0.025, abs=1e-4)


def test_upper_body_hold_keeps_the_waist_and_arms_at_the_stand_pose(walks: dict[str, RobotTrajectory],
                                                                   robot: Robot) -> None:
    demo = plan_footsteps(robot, walks["bvh_walk"], lead_in=0.5)
    held = plan_footsteps(robot, walks["bvh_walk"], lead_in=0.5, upper_body="hold")
    others = np.array([n not in robot.joint_group("legs") for n in robot.joint_names])
    stand = robot.split_q(robot.pose_q("stand"))[2]
    assert np.all(held.trajectory.joint_pos[:, others] == stand[others])
    assert np.abs(demo.trajectory.joint_pos[:, others] - stand[others]).max() > 0.1  # the demo's arms swing
    assert held.stats["ik_sole_error_max"] < 1e-8 and held.stats["upper_body"] == "hold"
    with pytest.raises(InputError, match=r'^upper_body = "wave": must be "auto", "demo" or "hold"$'):
        FootstepConfig(upper_body="wave")  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^leg_stiffness = -1\.0: must be >= 0$"):
        FootstepConfig(leg_stiffness=-1.0)
    with pytest.raises(InputError, match=r'^leg_stiffness = inf: must be finite \("auto" by default, 0: off\)$'):
        FootstepConfig(leg_stiffness=float("inf"))
    with pytest.raises(InputError, match=r'^step_scale = "max": must be a number or "auto" \(the default\)$'):
        FootstepConfig(step_scale="max")  # type: ignore[arg-type]


def run(item, **cfg):
    return MujocoExecutor(MujocoExecutorConfig(plot=False, **cfg)).execute(item, StageContext())


@pytest.mark.parametrize(("clip", "slip_mm", "inside"), [("pig_walk", 5.0, 0.97), ("bvh_walk", 10.0, 0.95)])
def test_retargeted_walk_plays_dynamically_from_its_footsteps(walks, clip, slip_mm, inside):
    rollout = run(walks[clip], balance="footsteps", lead_in=1.0)
    stats = rollout.summary_stats
    assert not rollout.fell, stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 6
    # the "auto" defaults keep HOAP-2's walk as it was: the demonstration's upper body, step_scale 0.5, its servos
    # (3.5 times its pendulum) not boosted; the plan's multibody ZMP is inside in 0.972 (PiG) / 0.992 (BVH)
    assert (stats["upper_body"], stats["step_scale"], stats["balance_plan"]["leg_stiffness_boosted_joints"]) \
        == ("demo", 0.5, 0) and "leg_stiffness_gain_max" not in stats
    assert stats["balance_plan"]["plan_zmp_inside_fraction"] > 0.9
    planned = 0.5 * np.linalg.norm(stats["reference_travel_m"])
    assert np.linalg.norm(stats["travel_m"]) > 0.75 * planned  # measured 0.46 of 0.45 (PiG), 0.47 of 0.49 (BVH)
    # measured 3.8 mm (PiG), 2.1 mm (BVH) with riley since d4864eb (its touch-downs led onto the sole pose); before
    # 2.2 and 1.1 mm, open loop 2.0, 2.0
    assert stats["foot_slip_max_mm"] < slip_mm
    assert stats["zmp_inside_fraction"] > inside  # measured 0.988 (PiG), 0.992 (BVH); open loop 0.985, 0.995
    assert stats["feedback_gain"] == 1.5 and stats["feedback_com_error_rms_m"] < 0.005  # measured 1.4 mm, 0.8 mm


def test_without_feedback_the_walk_plays_open_loop(walks):
    """feedback_gain = 0: the plan's targets are sent as they are (no feedback stats); the default's feedback
    changes them (by the CoM error it measured) and the walk still stands."""
    open_loop = run(walks["pig_walk"], balance="footsteps", lead_in=0.5, footsteps=FootstepConfig(feedback_gain=0.0))
    closed = run(walks["pig_walk"], balance="footsteps", lead_in=0.5)
    assert "feedback_com_error_rms_m" not in open_loop.summary_stats and not open_loop.fell and not closed.fell
    assert np.abs(closed.joint_target - open_loop.joint_target).max() > 1e-3


def test_contact_zmp_of_the_walk_is_the_multibody_zmp_of_its_logged_states(walks, robot):
    """Independent check of the logged ZMP (MuJoCo sole contact forces) while walking: the ZMP of Pinocchio's
    centroidal dynamics on the logged states (CoM, centroidal angular momentum, finite differences at 1 kHz).
    The cart-table ZMP of the logged CoM leaves out the limbs' angular momentum and is centimetres off."""
    rollout = run(walks["pig_walk"], balance="footsteps", lead_in=1.0, record_rate=1000.0)
    assert not rollout.fell
    m, d = robot.model, robot.model.createData()
    dt = float(np.median(np.diff(rollout.time)))
    qs = np.array([robot.q(rollout.base_pos[t], rollout.base_quat[t], rollout.joint_pos[t])
                   for t in range(len(rollout.time))])
    com = np.array([pin.centerOfMass(m, d, q) for q in qs])
    assert np.max(np.abs(com - rollout.com)) < 1e-9
    vs = np.array([pin.difference(m, qs[max(t - 1, 0)], qs[min(t + 1, len(qs) - 1)]) for t in range(len(qs))])
    momentum = np.array([np.array(pin.computeCentroidalMomentum(m, d, q, v / (2 * dt)).angular)
                         for q, v in zip(qs, vs, strict=True)])
    dl = np.gradient(momentum, dt, axis=0)
    acc = np.gradient(np.gradient(com, dt, axis=0), dt, axis=0)
    ok = np.isfinite(rollout.zmp[:, 0]) & (rollout.time > 0.1)
    fz = robot.mass * (acc[ok, 2] + GRAVITY)
    lever = com[ok, 2] * robot.mass
    multibody = np.stack([com[ok, 0] - (lever * acc[ok, 0] + dl[ok, 1]) / fz,
                          com[ok, 1] - (lever * acc[ok, 1] - dl[ok, 0]) / fz], axis=1)
    cart = com[ok, :2] - com[ok, 2:3] * acc[ok, :2] / (acc[ok, 2:3] + GRAVITY)
    err = np.linalg.norm(multibody - rollout.zmp[ok], axis=1)
    cart_err = np.linalg.norm(cart - rollout.zmp[ok], axis=1)
    assert np.percentile(err, 95) < 0.008  # m; measured 4.3 mm
    assert np.percentile(cart_err, 95) > 3 * np.percentile(err, 95)  # measured 35.6 mm


def test_footsteps_playback_is_deterministic(walks):
    a = run(walks["bvh_walk"], balance="footsteps", lead_in=0.5)
    b = run(walks["bvh_walk"], balance="footsteps", lead_in=0.5)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)
    np.testing.assert_array_equal(a.zmp, b.zmp)
    assert not a.fell and a.summary_stats["balance"] == "footsteps"


def test_an_infinite_feedback_gain_is_refused_naming_the_key() -> None:
    with pytest.raises(InputError, match=r"^feedback_gain = inf: must be finite \(1\.5 by default, 0: open loop\)$"):
        FootstepConfig(feedback_gain=float("inf"))
    assert FootstepConfig(feedback_gain=1e3).feedback_gain == 1e3  # large but finite: the shift is clipped


def test_bad_footstep_settings_name_the_key(walks, robot):
    traj = walks["pig_walk"]
    with pytest.raises(InputError, match=r"^step_scale = 1\.5: must be in \(0, 1\]$"):  # when the config is read
        FootstepConfig(step_scale=1.5)
    with pytest.raises(InputError, match=r"^clearance = 0\.2: must be in \[0, 0\.1\) m$"):
        FootstepConfig(clearance=0.2)
    with pytest.raises(InputError, match=r"^feedback_gain = -1\.0: must be >= 0$"):
        FootstepConfig(feedback_gain=-1.0)
    with pytest.raises(InputError, match=r"^com_drop = -0\.01: must be >= 0$"):
        FootstepConfig(com_drop=-0.01)
    with pytest.raises(InputError, match=r"\[execute.footsteps\] com_drop = 0.2 m must be in \[0, 0.138\) m"):
        run(traj, balance="footsteps", footsteps=FootstepConfig(com_drop=0.2))  # the robot's CoM height: when run
    with pytest.raises(InputError, match=r"shorter than twice min_double_support \(0.3 s\).*\[execute.footsteps\]"):
        run(traj, balance="footsteps", footsteps=FootstepConfig(min_double_support=0.3))


def test_toe_off_turns_the_rear_sole_about_its_toe_edge(walks, robot):
    plan = plan_footsteps(robot, walks["bvh_walk"], lead_in=1.0, step_scale=0.7, toe_off=0.3)
    traj, gait = plan.trajectory, plan.gait
    assert plan.stats["ik_sole_error_max"] < 1e-8 and plan.stats["ik_frames_at_leg_limit"] == 0
    toe_off = gait.contacts & (gait.sole_pitch > 1e-6)
    assert toe_off.sum() > 10 and gait.sole_pitch.max() <= 0.3 + 1e-12
    rate = np.abs(np.diff(gait.sole_pitch, axis=0)).max() * traj.rate
    assert rate < 6.0 * 1.01  # TOE_RATE
    m, d = robot.model, robot.model.createData()
    frames = [robot.frame_id(f) for f in ("l_sole", "r_sole")]
    half = robot.description.feet.sole_size[0] / 2
    for t, side in zip(*np.nonzero(toe_off), strict=True):
        pin.framesForwardKinematics(m, d, robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        toe = d.oMf[frames[side]].act(np.array([half, 0.0, 0.0]))
        heel = d.oMf[frames[side]].act(np.array([-half, 0.0, 0.0]))
        assert abs(toe[2]) < 1e-8 and heel[2] > -1e-9  # pivoting on the toe edge, heel up


@pytest.mark.parametrize("clip", ["pig_walk", "bvh_walk"])
def test_longer_steps_with_toe_off_play_without_falling(walks, clip):
    """step_scale 0.7 with flat feet: the BVH walk falls (5.5 s of 6.4 s); with toe-off both stand."""
    rollout = run(walks[clip], balance="footsteps", lead_in=1.0,
                  footsteps=FootstepConfig(step_scale=0.7, toe_off=0.3))
    stats = rollout.summary_stats
    assert not rollout.fell, stats
    assert stats["touchdowns"] == 6
    assert np.linalg.norm(stats["travel_m"]) > 0.55  # m; measured 0.61 (PiG), 0.57 (BVH)


def test_the_auto_options_parse_from_a_config_table_and_a_bad_word_names_the_key() -> None:
    from pipeline.config import build_options
    from pipeline.errors import ConfigError

    default = build_options(MujocoExecutorConfig, {}, "execute", "mujoco").footsteps
    assert (default.leg_stiffness, default.upper_body, default.step_scale, default.toe_out) == ("auto",) * 4
    table = {"footsteps": {"leg_stiffness": 5, "step_scale": 0.4, "upper_body": "hold", "toe_out": 0}}
    given = build_options(MujocoExecutorConfig, table, "execute", "mujoco").footsteps
    assert (given.leg_stiffness, given.step_scale, given.upper_body, given.toe_out) == (5.0, 0.4, "hold", 0.0)
    with pytest.raises(ConfigError, match=r"^\[execute.footsteps\] leg_stiffness must be float \| 'auto', got str"):
        build_options(MujocoExecutorConfig, {"footsteps": {"leg_stiffness": "max"}}, "execute", "mujoco")


def test_the_toe_out_option_reaches_the_plan_and_a_bad_value_names_the_key(walks: dict[str, RobotTrajectory],
                                                                          robot: Robot) -> None:
    """``[execute.footsteps] toe_out = 0``: the executor's plan puts every sole along the walking direction (HOAP-2's
    BVH walk, one plan at a fixed step scale and upper body; "auto" keeps its toe-out, its plan passes)."""
    from pipeline.robot.simulation import Simulation
    from plugins.mujoco_execute._motion import plan_motion

    walk = walks["bvh_walk"]
    own = extract_footsteps(robot, walk)
    assert np.ptp([f.yaw for f in own]) > 0.1  # rad: its soles point different ways (it toes out)
    cfg = MujocoExecutorConfig(plot=False, balance="footsteps", lead_in=0.5,
                               footsteps=FootstepConfig(step_scale=0.5, upper_body="hold", toe_out=0.0))
    motion = plan_motion(cfg, robot, walk, Simulation(robot, cfg.timestep).servo_gains()[0])
    assert motion.stats["toe_out"] == motion.stats["balance_plan"]["toe_out"] == 0.0
    assert motion.desired is not None
    planned = extract_footsteps(robot, dataclasses.replace(motion.trajectory, joint_pos=motion.desired))
    assert len(planned) == len(own)
    yaws = np.array([f.yaw for f in planned])
    np.testing.assert_allclose(yaws, yaws[0], atol=1e-6)  # one heading: the walk is straight, every sole along it
    for bad, rule in ((1.5, r"must be in \[0, 1\]"), (float("nan"), r"must be in \[0, 1\]"),
                      ("out", r"must be a number or \"auto\"")):
        with pytest.raises(InputError, match=rf"^toe_out = .*: {rule}"):
            FootstepConfig(toe_out=bad)  # type: ignore[arg-type]
