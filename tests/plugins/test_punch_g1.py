"""The punch on the Unitree G1 from its robot.toml alone (issue #25): the same learner, settings and executor.

G1's robot.toml ``[tasks.punch]`` names its right arm (7 joints), wrist site and hand capsule, scales the punch and
the ball by its arm over HOAP-2's (1.61) and turns on the servo-compliance offsets (its 33 kg sag on its ankle
servos otherwise). The hand capsule collides only through explicit contact pairs in G1's model, so the scene adds
one for the fist and the ball. A 2-episode PGPE run learns on G1 and its policy is executed in MuJoCo.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import Policy, Rollout
from pipeline.robot import load_robot
from pipeline.robot.description import load_description
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.punch import PunchEnvConfig, PunchExecutor, PunchLearner, PunchLearnerConfig
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import PunchMotionConfig
from plugins.punch.punch_arm import punch_arm
from plugins.punch.scene import fist_front

from ..robot._edited import edited_robot_folder


@pytest.fixture(scope="module")
def g1() -> Robot:
    return load_robot("g1")


def test_the_ball_is_scaled_to_g1_s_arm_and_placed_ahead_of_its_fist(g1):
    env = PunchEnv(g1)
    arm, stated = punch_arm(g1), env.settings.ball
    assert arm.joints == g1.joint_group("right_arm") and len(arm.joints) == 7 and arm.servo_compliance
    assert arm.length_scale == pytest.approx(1.606343)
    assert env.ball == stated.scaled(arm.length_scale)
    assert env.ball.radius == pytest.approx(0.0321, abs=1e-4) and env.ball.mass == pytest.approx(0.414, abs=1e-3)
    assert env.ball_start - fist_front(g1, env.q0) == pytest.approx([env.ball.gap + env.ball.radius, 0, 0], abs=1e-12)
    # G1's hand collides through explicit pairs only: the scene pairs the fist with the ball; HOAP-2 needs none
    assert env.sim.model.npair == g1.mj_model.npair + 1
    hoap2 = load_robot("hoap2")
    assert PunchEnv(hoap2).sim.model.npair == hoap2.mj_model.npair


def baseline(robot: Robot, settings: PunchEnvConfig | None = None) -> PunchEnv:
    env = PunchEnv(robot, settings)
    run_episode(env, lambda x: 0.0, record=True)  # the CoM held still: only the arm punches
    return env


def test_the_baseline_punch_hits_the_ball_and_g1_stands_still(g1):
    env = baseline(g1)
    com_x = np.array(env.record.com)[:, 0]
    print(f"\nG1 baseline (CoM held still): ball momentum {env.ball_momentum:.4f} kg·m/s, hit at "
          f"{env.punch_hit_time} s, CoM x range {1000 * np.ptp(com_x):.1f} mm")
    assert not (env.jumped or env.fell) and env.punch_hit_time is not None
    assert env.hit_time == env.punch_hit_time > env.settings.motion.start  # nothing touches the ball before
    assert env.ball_momentum > 0.05 and np.ptp(com_x) < 0.01


def test_without_the_compliance_offsets_g1_rocks_into_the_ball_before_the_punch(g1, tmp_path):
    bare = Robot(load_description(edited_robot_folder(tmp_path, "g1", "servo_compliance = true",
                                                      "servo_compliance = false")))
    env = baseline(bare)
    com_x = np.array(env.record.com)[:, 0]
    assert np.ptp(com_x) > 0.03  # [m] it sags forward on its ankle servos and rocks
    assert env.hit_time is not None and env.hit_time < env.settings.motion.start  # the fist meets the ball early
    on = baseline(bare, PunchEnvConfig(compliance=True))  # the option does what robot.toml's key does
    assert on.ball_momentum == baseline(g1).ball_momentum and on.hit_time == on.punch_hit_time


def test_g1_learns_and_executes_the_punch(tmp_path):
    ctx = StageContext(robot_name="g1", seed=3, extras_dir=tmp_path, show_progress=False)
    # 2 PGPE episodes (one ± pair) of the default task with the punch 2.5 s earlier (t_a = 1 s, 1.7 s episodes)
    early = PunchEnvConfig(duration=1.7, motion=PunchMotionConfig(start=1.0), reward_bias=0.0)
    config = PunchLearnerConfig(episodes=2, plot=False, checkpoint_every=0, env=early)
    policy = PunchLearner(config).learn(None, ctx)
    assert isinstance(policy, Policy) and policy.robot == "g1" and policy.learning_curve.shape == (2,)
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(policy, ctx)
    assert isinstance(rollout, Rollout) and rollout.robot == "g1"
    stats = rollout.summary_stats
    print(f"\nG1 after 2 PGPE episodes: ball momentum {stats['ball_momentum_kg_m_s']:.4f} kg·m/s, hit at "
          f"{stats['hit_time_s']} s")
    assert not rollout.fell and not stats["jumped"]
    assert stats["hit_time_s"] is not None and stats["hit_time_s"] > early.motion.start
    assert stats["ball_momentum_kg_m_s"] > 0.05
    assert np.all(rollout.contacts.all(axis=1))  # both soles down throughout
