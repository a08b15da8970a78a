"""pipeline.robot.playback and pipeline.robot.limits: one servo playback and one joint-limit check for the mujoco
executor, the squat executor and the hardware preflight (issue #21)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.bridge.preflight import Limits, preflight, simulate
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.limits import check_joint_limits
from pipeline.robot.playback import PlaybackConfig, play, play_trajectory
from pipeline.robot.simulation import Simulation
from pipeline.stages import StageContext
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig

ARRAYS = ("time", "joint_pos", "joint_target", "base_pos", "base_quat", "com", "zmp", "contacts", "support_margin")


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def wave(robot, seconds: float = 1.5, rate: float = 50.0) -> RobotTrajectory:
    """The stand pose with the shoulders swinging (seeded phases)."""
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    t = np.arange(int(seconds * rate) + 1) / rate
    q = np.tile(joints, (len(t), 1))
    rng = np.random.default_rng(3)
    for j, name in enumerate(robot.joint_names):
        if "shoulder" in name:
            q[:, j] += 0.3 * np.sin(2 * np.pi * rng.uniform(0.5, 1.0) * t)
    return RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (len(t), 1)), base_quat=np.tile(quat, (len(t), 1)),
                           joint_pos=np.clip(q, robot.lower, robot.upper))


def test_the_executor_the_preflight_and_the_playback_simulate_a_trajectory_alike(robot):
    traj = wave(robot)
    executor = MujocoExecutor(MujocoExecutorConfig(plot=False, record_rate=traj.rate)).execute(
        traj, StageContext(show_progress=False))
    for rollout in (simulate(traj, robot), play_trajectory(robot, traj, PlaybackConfig(record_rate=traj.rate))):
        for key in ARRAYS:
            np.testing.assert_array_equal(getattr(rollout, key), getattr(executor, key), err_msg=key)
        assert {k: v for k, v in executor.summary_stats.items() if k in rollout.summary_stats} == \
            rollout.summary_stats
    assert len(executor.time) == traj.n_frames and not executor.fell
    assert executor.summary_stats["balance"] == "off"  # the executor's own figures come on top


def test_playback_records_at_the_record_rate_and_tracks_the_targets(robot):
    traj = wave(robot)
    rollout = play_trajectory(robot, traj, PlaybackConfig(record_rate=25.0))
    np.testing.assert_allclose(rollout.time, np.arange(0, 1.5 + 1e-9, 0.04), atol=1e-12)
    np.testing.assert_allclose(rollout.joint_target, traj.joint_pos[::2], atol=1e-12)  # 25 Hz of 50 Hz samples
    assert rollout.summary_stats["tracking_rms_rad"] < 0.02
    assert rollout.summary_stats["source"] == "trajectory" and not rollout.fell


def test_playback_stops_when_the_robot_falls(robot):
    """The waist bends forward to its limit within 1 s and stays there: the robot tips over (at 1.33 s)."""
    traj = wave(robot, seconds=3.0)
    waist = robot.joint_names.index("waist_pitch")
    bend = np.array(traj.joint_pos)
    bend[:, waist] = np.clip(np.arange(traj.n_frames) / traj.rate, 0.0, 1.0) * robot.upper[waist]
    falling = dataclasses.replace(traj, joint_pos=np.clip(bend, robot.lower, robot.upper))
    rollout = play_trajectory(robot, falling, PlaybackConfig())
    assert rollout.fell and rollout.summary_stats["fall_time_s"] == rollout.time[-1]
    assert 1.0 < rollout.time[-1] < 2.0


def test_desired_angles_are_what_the_desired_tracking_error_measures(robot):
    traj = wave(robot)
    sim = Simulation(robot)
    targets = np.asarray(traj.joint_pos)
    times = np.arange(traj.n_frames) / traj.rate
    q0 = robot.q(traj.base_pos[0], traj.base_quat[0], targets[0])
    plain = play(sim, q0, times, targets, PlaybackConfig(record_rate=traj.rate))
    offset = play(Simulation(robot), q0, times, targets, PlaybackConfig(record_rate=traj.rate),
                  desired=targets + 0.1)
    np.testing.assert_array_equal(offset.joint_pos, plain.joint_pos)  # the desired angles are only compared to
    assert offset.summary_stats["desired_tracking_rms_rad"] == pytest.approx(
        float(np.sqrt(np.mean((plain.joint_pos - targets - 0.1) ** 2))), rel=1e-12)


def test_one_limit_check_names_frame_joint_value_limits_and_fix(robot):
    q = np.tile(robot.split_q(robot.pose_q("stand"))[2], (4, 1))
    check_joint_limits(q, robot)
    j = robot.joint_names.index("l_knee")
    q[2, j] = robot.upper[j] + 0.5
    message = (rf"trajectory frame 2: joint l_knee = {q[2, j]:.4f} rad is outside its limits "
               rf"\[{robot.lower[j]:.4f}, {robot.upper[j]:.4f}\]; clip or re-retarget it")
    with pytest.raises(InputError, match=message) as caught:
        check_joint_limits(q, robot)
    assert caught.value.evidence["frame"] == 2 and caught.value.evidence["joint"] == "l_knee"
    traj = dataclasses.replace(wave(robot, seconds=0.06), joint_pos=q)
    for run in (lambda: MujocoExecutor(MujocoExecutorConfig(plot=False)).execute(traj, StageContext()),
                lambda: preflight(traj, robot, Limits(velocity=1e3, effort=1e3)),
                lambda: play_trajectory(robot, traj, PlaybackConfig())):
        with pytest.raises(InputError, match=message):
            run()


def _per_step_play(robot, sim: Simulation, q0, times, targets, record_every: int):
    """The playback written plainly (issue #24's reference): each physics step's target interpolated on its own and
    sent with ``sim.step``; every ``record_every``-th step synced and recorded."""
    from pipeline.robot.playback import interpolate

    sim.reset(q0, targets[0])
    n_steps = round(times[-1] / sim.timestep)
    joint_pos, com, zmp, margin, target_rows = [], [], [], [], []
    for step in range(n_steps + 1):
        target = interpolate(times, targets, step * sim.timestep)
        if step % record_every == 0:
            sim.sync()
            contact = sim.contact_state()
            joint_pos.append(sim.joint_pos())
            com.append(sim.com())
            zmp.append(contact.zmp)
            margin.append(contact.margin)
            target_rows.append(target)
        if step < n_steps:
            sim.step(target)
    return {"joint_pos": np.array(joint_pos), "com": np.array(com), "zmp": np.array(zmp),
            "support_margin": np.array(margin), "joint_target": np.array(target_rows)}


def test_the_block_playback_is_the_per_step_playback_to_the_last_bit(robot):
    """Targets interpolated for a block of steps at once and written as precomputed control rows give the same
    rollout as interpolating and sending every step's target on its own."""
    traj = wave(robot, seconds=0.6)
    times = np.arange(traj.n_frames) / traj.rate
    targets = np.asarray(traj.joint_pos)
    q0 = robot.q(traj.base_pos[0], traj.base_quat[0], targets[0])
    rollout = play(Simulation(robot, 0.001), q0, times, targets, PlaybackConfig(record_rate=100.0))
    reference = _per_step_play(robot, Simulation(robot, 0.001), q0, times, targets, record_every=10)
    assert len(rollout.time) == 61
    for key, value in reference.items():
        np.testing.assert_array_equal(getattr(rollout, key), value, err_msg=key)


def test_controls_are_the_rows_set_targets_writes(robot):
    sim = Simulation(robot)
    rows = np.random.default_rng(4).uniform(robot.lower, robot.upper, (5, robot.n))
    controls = sim.controls(rows)
    assert controls.shape == (5, sim.model.nu)
    for row, expected in zip(rows, controls, strict=True):
        sim.set_targets(row)
        np.testing.assert_array_equal(sim.data.ctrl, expected)


def test_a_simulation_at_the_scene_timestep_shares_the_model_and_another_copies_it(robot):
    scene_step = robot.mj_model.opt.timestep
    assert Simulation(robot, scene_step).model is robot.mj_model
    faster = Simulation(robot, scene_step / 2)
    assert faster.model is not robot.mj_model and faster.timestep == scene_step / 2
    assert robot.mj_model.opt.timestep == scene_step  # the scene itself untouched
