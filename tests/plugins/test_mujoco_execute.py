"""The mujoco executor plays trajectories under position servos and reports balance."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import Policy, RobotTrajectory
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.testing import check_deterministic
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig


def stand_trajectory(seconds=1.0, rate=50.0, wave=0.0):
    robot = load_robot("hoap2")
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    t = np.arange(int(seconds * rate) + 1) / rate
    q = np.tile(joints, (len(t), 1))
    q[:, robot.joint_names.index("r_shoulder_roll")] -= wave * np.sin(np.pi * t / seconds)
    return RobotTrajectory(robot="hoap2", joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (len(t), 1)), base_quat=np.tile(quat, (len(t), 1)), joint_pos=q)


def run(item, **cfg):
    return MujocoExecutor(MujocoExecutorConfig(plot=False, **cfg)).execute(item, StageContext())


def test_plays_an_arm_wave_and_tracks_it():
    traj = stand_trajectory(seconds=1.0, wave=0.8)
    rollout = run(traj)
    assert rollout.time[-1] == pytest.approx(1.0)
    assert not rollout.fell and np.all(rollout.contacts)
    stats = rollout.summary_stats
    assert stats["tracking_rms_rad"] < 0.05 and stats["zmp_inside_fraction"] == 1.0
    j = rollout.joint_names.index("r_shoulder_roll")
    assert rollout.joint_pos[:, j].min() < -0.6  # the arm really moved


def test_detects_a_fall():
    robot = load_robot("hoap2")
    traj = stand_trajectory(seconds=2.0)
    q = np.array(traj.joint_pos)
    q[:, robot.joint_names.index("waist_pitch")] = np.linspace(0, 1.5, len(q))  # bend far forward, fast
    q[:, robot.joint_names.index("l_shoulder_pitch")] = np.linspace(1.57, -1.5, len(q))
    q[:, robot.joint_names.index("r_shoulder_pitch")] = np.linspace(1.57, -1.5, len(q))
    bent = RobotTrajectory(robot="hoap2", joint_names=traj.joint_names, rate=traj.rate, base_pos=traj.base_pos,
                           base_quat=traj.base_quat, joint_pos=q)
    rollout = run(bent)
    assert rollout.fell and rollout.summary_stats["fall_time_s"] < 2.0
    assert rollout.summary_stats["zmp_inside_fraction"] < 1.0


def test_trajectory_outside_limits_names_frame_joint_and_limit():
    traj = stand_trajectory(seconds=0.2)
    q = np.array(traj.joint_pos)
    q[5, 3] = 3.0
    bad = RobotTrajectory(robot="hoap2", joint_names=traj.joint_names, rate=traj.rate, base_pos=traj.base_pos,
                          base_quat=traj.base_quat, joint_pos=q)
    with pytest.raises(InputError, match=r"trajectory frame 5: joint l_knee = 3.0000 rad is outside its limits"):
        run(bad)


def test_policy_input_is_refused_clearly():
    policy = Policy(task="punch", algorithm="ac", robot="hoap2", theta=np.zeros(2), learning_curve=np.zeros(1),
                    seed=0)
    with pytest.raises(InputError, match=r"running a 'punch' policy needs that task's executor"):
        run(policy)


def test_deterministic():
    check_deterministic(lambda: run(None, duration=0.3))


def test_logged_com_and_zmp_agree_with_an_independent_computation():
    """CoM from Pinocchio on the logged states; ZMP from the cart-table model on the logged CoM."""
    from pipeline.testing import rollout_com_zmp_disagreement

    robot = load_robot("hoap2")
    rollout = run(stand_trajectory(seconds=2.0, wave=0.6))
    com_err, zmp_p95 = rollout_com_zmp_disagreement(robot, rollout, keep=rollout.time > 0.3)
    assert com_err < 1e-9
    assert zmp_p95 < 0.0015  # m; measured 0.6 mm while the ZMP sweeps 8 mm


def test_footstep_and_zmp_options_are_sub_tables_and_the_flat_keys_say_where_they_went():
    from pipeline.config import build_options
    from pipeline.errors import ConfigError
    from plugins.mujoco_execute import FootstepConfig, ZmpConfig

    table = {"balance": "footsteps", "footsteps": {"step_scale": 0.7, "toe_off": 0.3}, "zmp": {"margin": 0.01}}
    cfg = build_options(MujocoExecutorConfig, table, "execute", "mujoco")
    assert cfg.footsteps == FootstepConfig(step_scale=0.7, toe_off=0.3) and cfg.zmp == ZmpConfig(margin=0.01)
    assert build_options(MujocoExecutorConfig, {}, "execute", "mujoco").footsteps.clearance == 0.025
    with pytest.raises(ConfigError, match=r"^\[execute.footsteps\] step_scale = 1\.5: must be in \(0, 1\]$"):
        build_options(MujocoExecutorConfig, {"footsteps": {"step_scale": 1.5}}, "execute", "mujoco")
    with pytest.raises(ConfigError, match=r"^\[execute.zmp\] margin = -0\.01: must be >= 0$"):
        build_options(MujocoExecutorConfig, {"zmp": {"margin": -0.01}}, "execute", "mujoco")
    with pytest.raises(ConfigError, match=r"\[execute\] step_scale moved to \[execute.footsteps\] step_scale"):
        build_options(MujocoExecutorConfig, {"step_scale": 0.7}, "execute", "mujoco")
    with pytest.raises(ConfigError, match=r"\[execute\] zmp_margin moved to \[execute.zmp\] margin"):
        build_options(MujocoExecutorConfig, {"zmp_margin": 0.01}, "execute", "mujoco")
    with pytest.raises(ConfigError, match=r"\[execute.footsteps\] unknown key 'step_clearance'"):
        build_options(MujocoExecutorConfig, {"footsteps": {"step_clearance": 0.02}}, "execute", "mujoco")
