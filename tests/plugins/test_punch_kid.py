"""The punch on the second humanoid, ``kid``, from its robot.toml alone (issue #21 problem 5).

robot.toml ``[tasks.punch]`` names the punching arm (a ``[groups]`` group), its hand and shoulder (``[frames]``), the
fist geom that places the ball, the ready-pose IK's start angles and the scale of the punch's distances and of the
ball for the arm (kid's 0.41 m arm over HOAP-2's 0.201 m, for which the defaults are stated). A short PGPE run learns
on kid and its policy is executed in MuJoCo with the learner's and executor's default options.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import Policy, Rollout
from pipeline.errors import RobotError
from pipeline.robot import load_robot
from pipeline.robot.description import load_description
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.punch import PunchEnvConfig, PunchExecutor, PunchLearner, PunchLearnerConfig
from plugins.punch.controller import PunchController, hand_relative
from plugins.punch.env import PunchEnv
from plugins.punch.options import PunchMotionConfig
from plugins.punch.punch_arm import punch_arm
from plugins.punch.scene import fist_front

from ..robot._edited import edited_robot_folder


@pytest.fixture(scope="module")
def kid() -> Robot:
    return load_robot("kid")


def arm_length(robot: Robot) -> float:
    """[m] shoulder -> elbow -> hand of the punching side, from the keypoint frames at the stand pose."""
    q = robot.pose_q("stand")
    s, e, h = (robot.frame_placement(robot.keypoint_frame(f"right_{k}"), q)[0] for k in ("shoulder", "elbow", "hand"))
    return float(np.linalg.norm(e - s) + np.linalg.norm(h - e))


def test_kid_s_punching_arm_comes_from_robot_toml(kid):
    arm = punch_arm(kid)
    assert arm.joints == kid.joint_group("right_arm") == ("r_shoulder_pitch", "r_shoulder_roll", "r_elbow")
    assert arm.hand_frame == kid.keypoint_frame("right_hand") and arm.fist_geom == "r_hand_col"
    hoap2 = load_robot("hoap2")
    assert punch_arm(hoap2).length_scale == 1.0 and len(punch_arm(hoap2).joints) == 4
    # the declared scale is the ratio of the two models' arms
    assert arm_length(hoap2) == pytest.approx(0.201, abs=1e-9) and arm_length(kid) == pytest.approx(0.41, abs=1e-9)
    assert arm.length_scale == pytest.approx(arm_length(kid) / arm_length(hoap2), abs=1e-6)


def test_the_ready_pose_and_the_ball_scale_with_kid_s_arm(kid):
    env = PunchEnv(kid)
    motion, ball, scale = env.settings.motion, env.settings.ball, punch_arm(kid).length_scale
    hand, _ = hand_relative(kid, env.q0)
    shoulder_p, _ = kid.frame_placement(kid.keypoint_frame("right_shoulder"), env.q0)
    pelvis_p, pelvis_r = kid.frame_placement(kid.description.base_body, env.q0)
    shoulder = pelvis_r.T @ (shoulder_p - pelvis_p)
    # the fist at (q, shoulder y, shoulder z - hand drop) from the pelvis, q and the drop scaled to the arm
    assert hand == pytest.approx([scale * motion.bias, shoulder[1], shoulder[2] - scale * motion.hand_drop], abs=1e-4)
    assert hand[0] > 2 * motion.bias  # HOAP-2's 0.12 m would leave kid's elbow folded past its limit
    idx = list(punch_arm(kid).indices)
    assert np.all(env.q0[7 + np.array(idx)] > kid.lower[idx]) and np.all(env.q0[7 + np.array(idx)] < kid.upper[idx])
    # the ball is scaled with the arm (lengths x scale, mass x scale^3: the same density) and hangs gap + radius
    # ahead of the fist's most forward point, as for HOAP-2
    assert (env.ball.radius, env.ball.gap) == pytest.approx((scale * ball.radius, scale * ball.gap), rel=1e-12)
    assert env.ball.mass == pytest.approx(scale**3 * ball.mass, rel=1e-12) and env.ball.dampratio == ball.dampratio
    assert env.ball_start - fist_front(kid, env.q0) == pytest.approx([env.ball.gap + env.ball.radius, 0.0, 0.0],
                                                                     abs=1e-12)


def test_the_controller_tracks_the_scaled_punch_on_kid(kid):
    env = PunchEnv(kid)
    ctrl = PunchController(kid, env.settings.control, env.settings.motion)
    ctrl.reset(env.q0)
    motion, dt, err = env.settings.motion, 0.005, 0.0
    for i in range(round(4.0 / dt)):  # to full extension, the CoM still
        t = i * dt
        ctrl.step(t, 0.0, dt)
        err = max(err, abs(hand_relative(kid, ctrl.q)[0][0] - ctrl.scale * motion.reference(t + dt)[0]))
    assert err < 2e-3  # [m] of a 2 * 0.061 m stroke
    reach = hand_relative(kid, ctrl.q)[0][0]
    assert reach == pytest.approx(ctrl.scale * motion.reference(4.0)[0], abs=2e-3)


def test_kid_learns_and_executes_the_punch_from_its_robot_toml_alone(tmp_path):
    ctx = StageContext(robot_name="kid", seed=3, extras_dir=tmp_path, show_progress=False)
    # 2 PGPE episodes (one ± pair) of the default task with the punch 2.5 s earlier (t_a = 1 s, 1.7 s episodes)
    early = PunchEnvConfig(duration=1.7, motion=PunchMotionConfig(start=1.0), reward_bias=0.0)
    config = PunchLearnerConfig(episodes=2, plot=False, checkpoint_every=0, env=early)
    policy = PunchLearner(config).learn(None, ctx)
    assert isinstance(policy, Policy) and policy.robot == "kid" and policy.learning_curve.shape == (2,)
    again = PunchLearner(config).learn(None, StageContext(robot_name="kid", seed=3, show_progress=False))
    assert np.array_equal(policy.theta, again.theta)  # seeded
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(policy, ctx)
    assert isinstance(rollout, Rollout) and rollout.robot == "kid"
    assert tuple(rollout.joint_names) == load_robot("kid").joint_names
    stats = rollout.summary_stats
    assert not rollout.fell and not stats["jumped"]
    assert stats["hit_time_s"] is not None and stats["hit_time_s"] > early.motion.start  # the punch hits
    assert stats["ball_momentum_kg_m_s"] > 0.02  # [kg m/s] the ball flies off (HOAP-2's baseline: 0.037)
    assert np.all(rollout.contacts.any(axis=1))  # a sole on the ground throughout


@pytest.mark.parametrize(("old", "new", "message"), [
    ('fist_geom = "r_hand_col"', 'fist = "r_hand_col"',
     r"robot.toml: \[tasks.punch\] lacks fist_geom; the punch needs arm, hand, shoulder, fist_geom, ready_arm"),
    ('fist_geom = "r_hand_col"', 'fist_geom = "r_fist"',
     r"robot.toml: \[tasks.punch\] fist_geom = 'r_fist' is no geom of kid.xml; name the hand's collision geom"),
    ("r_elbow = -1.2", "l_elbow = -1.2",
     r"robot.toml: \[tasks.punch\] ready_arm must map joints of the right_arm group \(r_shoulder_pitch"),
    ("length_scale = 2.039801", "length_scale = -1",
     r"robot.toml: \[tasks.punch\] length_scale must be a number > 0"),
    ('arm = "right_arm"', 'arm = "right_wing"',
     r"robot.toml: no joint group 'right_wing' in \[groups\]; add right_wing"),
])
def test_a_bad_tasks_punch_table_is_one_robot_error(tmp_path, old, new, message):
    robot = Robot(load_description(edited_robot_folder(tmp_path, "kid", old, new)))
    with pytest.raises(RobotError, match=message):
        punch_arm(robot)
