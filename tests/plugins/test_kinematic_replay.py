"""The kinematic replay (issue #24: readings of all frames into arrays, sole corners in one vectorised call, the hull
reused while the touching corners do not move) against the plain per-frame computation, to the last bit."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from pipeline.control.support import convex_hull, signed_distance, sole_corners
from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation
from plugins.mujoco_execute._kinematic_replay import CONTACT_TOLERANCE, replay_kinematic, sole_corners_many

from ..robot.test_playback import wave


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _per_frame(traj, robot):
    """The replay written plainly: each frame set, its CoM and sole corners read and its hull computed on its own."""
    sim = Simulation(robot)
    com, contacts, margin = [], [], []
    for t in range(traj.n_frames):
        sim.data.qpos[:] = robot.mj_qpos(robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
        mujoco.mj_kinematics(sim.model, sim.data)
        mujoco.mj_comPos(sim.model, sim.data)
        com.append(sim.com())
        corners = [sim.sole_corners(side) for side in (0, 1)]
        touching = [c[:, 2].min() < CONTACT_TOLERANCE for c in corners]
        contacts.append(touching)
        support = [c[:, :2] for side, c in enumerate(corners) if touching[side]]
        margin.append(signed_distance(com[-1][:2], convex_hull(np.concatenate(support))) if support else np.nan)
    return np.array(com), np.array(contacts), np.array(margin)


def _one_knee_bent(robot, traj):
    """The left knee bent in the second half: that sole leaves the ground (single support, then the same pose)."""
    q = np.array(traj.joint_pos)
    knee = robot.joint_names.index("l_knee")
    q[traj.n_frames // 2:, knee] = np.clip(q[traj.n_frames // 2:, knee] + 0.8, robot.lower[knee], robot.upper[knee])
    return dataclasses.replace(traj, joint_pos=q)


@pytest.mark.parametrize("case", ["wave", "one knee bent"])
def test_the_replay_is_the_per_frame_computation(robot, case):
    traj = wave(robot, seconds=1.0)
    if case == "one knee bent":
        traj = _one_knee_bent(robot, traj)
    rollout = replay_kinematic(traj, robot)
    com, contacts, margin = _per_frame(traj, robot)
    np.testing.assert_array_equal(rollout.com, com)
    np.testing.assert_array_equal(rollout.contacts, contacts)
    np.testing.assert_array_equal(rollout.support_margin, margin)
    expected_single = case == "one knee bent"
    assert bool((contacts.sum(axis=1) == 1).any()) == expected_single  # the case does what it says


def test_sole_corners_of_many_frames_are_the_corners_of_each(robot):
    rng = np.random.default_rng(2)
    position = rng.standard_normal((6, 2, 3))
    rotation = np.array([[np.linalg.qr(rng.standard_normal((3, 3)))[0] for _ in range(2)] for _ in range(6)])
    many = sole_corners_many(position, rotation, (0.1, 0.06))
    for f in range(6):
        for side in range(2):
            one = sole_corners(position[f, side], rotation[f, side], (0.1, 0.06))
            np.testing.assert_array_equal(many[f, side], one)
