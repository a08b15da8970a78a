"""The Unitree G1 model (models/g1, issue #25): it loads through the project's loader, Pinocchio and MuJoCo agree on
it, its figures match the published ones, and its stand keyframe stands for 10 s under the position servos.

models/g1/g1.xml is generated from the MuJoCo Menagerie's g1_mjx.xml (models/g1/upstream/, BSD-3-Clause, Unitree
Robotics) by models/g1/generate.py; the figures and their sources are in models/g1/SOURCES.md.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot import available_robots, load_robot
from pipeline.testing import kinematics_disagreement, standing_height

from ..conftest import REPO
from ._stand import stand

G1 = REPO / "models" / "g1"
LEG = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
JOINTS = (*(f"left_{j}_joint" for j in LEG), *(f"right_{j}_joint" for j in LEG),
          "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint",
          *(f"left_{j}_joint" for j in ARM), *(f"right_{j}_joint" for j in ARM))  # fmt: skip
# Published figures (models/g1/SOURCES.md): about 35 kg, 1.32 m standing, thigh + calf 0.6 m.
PUBLISHED_MASS, PUBLISHED_HEIGHT, PUBLISHED_LEG = 35.0, 1.32, 0.60
UPSTREAM_MASS = 33.341142  # kg: the sum of the <inertial> masses of upstream/g1_mjx.xml


@pytest.fixture(scope="module")
def robot():
    return load_robot("g1")


def site_frames(robot) -> list[str]:
    """Every site robot.toml names: keypoint frames and soles."""
    feet = robot.description.feet
    return sorted({*robot.description.frames.values(), feet.left_sole_site, feet.right_sole_site})


def test_g1_is_found_by_name_next_to_hoap2_and_kid():
    assert {"g1", "hoap2", "kid"} <= set(available_robots())


def test_29_joints_in_the_menagerie_order_each_driven_by_a_position_servo(robot):
    assert robot.n == 29 and robot.joint_names == JOINTS
    assert robot.nq == 36 and robot.nv == 35
    model = robot.mj_model  # checks MuJoCo's joint order against Pinocchio's
    assert model.nu == 29
    for a in range(model.nu):
        assert model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        joint = int(model.actuator_trnid[a, 0])
        assert model.actuator(a).name == model.joint(joint).name
        kp = model.actuator_gainprm[a, 0]
        assert kp > 0 and model.actuator_biasprm[a, 1] == -kp and model.actuator_biasprm[a, 2] < 0  # kp, kv servo
        assert np.allclose(model.actuator_ctrlrange[a], model.jnt_range[joint], rtol=0, atol=1e-12)  # inheritrange


def test_position_and_effort_limits_are_the_mjcf_ones_in_both_libraries(robot):
    model = robot.mj_model
    assert np.array_equal(robot.lower, model.jnt_range[1:, 0]) and np.array_equal(robot.upper, model.jnt_range[1:, 1])
    assert np.array_equal(np.asarray(robot.model.effortLimit[6:]), model.jnt_actfrcrange[1:, 1])
    limits = dict(zip(robot.joint_names, zip(robot.lower, robot.upper, strict=True), strict=True))
    # spot checks against upstream/g1_mjx.xml: a class range, and the per-joint ranges of the shoulder rolls
    assert limits["left_knee_joint"] == (-0.087267, 2.8798)
    assert limits["left_shoulder_roll_joint"] == (-1.5882, 2.2515)
    assert limits["right_shoulder_roll_joint"] == (-2.2515, 1.5882)
    efforts = dict(zip(robot.joint_names, model.jnt_actfrcrange[1:, 1], strict=True))
    assert (efforts["left_knee_joint"], efforts["left_ankle_pitch_joint"], efforts["left_wrist_yaw_joint"]) == (
        139.0, 50.0, 5.0)
    assert robot.description.effort_limit == max(efforts.values())


def _mujoco_at(robot, q):
    model = robot.mj_model
    data = mujoco.MjData(model)
    data.qpos[:] = robot.mj_qpos(q)
    mujoco.mj_forward(model, data)
    return model, data


def _disagreement(robot, q) -> tuple[float, float, float]:
    """Largest |CoM|, |site position| [m] and |site rotation| differences between Pinocchio and MuJoCo at q."""
    model, data = _mujoco_at(robot, q)
    com = float(np.max(np.abs(robot.com(q) - data.subtree_com[model.body(robot.description.base_body).id])))
    pos_err = rot_err = 0.0
    for name in site_frames(robot):
        pos, rot = robot.frame_placement(name, q)
        s = model.site(name).id
        pos_err = max(pos_err, float(np.max(np.abs(pos - data.site_xpos[s]))))
        rot_err = max(rot_err, float(np.max(np.abs(rot - data.site_xmat[s].reshape(3, 3)))))
    return com, pos_err, rot_err


def test_pinocchio_and_mujoco_agree_on_com_and_every_keypoint_frame_at_the_stand_pose(robot):
    assert max(_disagreement(robot, robot.pose_q("stand"))) < 1e-9  # measured 4e-16


def test_pinocchio_and_mujoco_agree_on_com_and_every_keypoint_frame_at_random_poses(robot):
    rng = np.random.default_rng(25)
    worst = max(max(_disagreement(robot, robot.random_q(rng))) for _ in range(10))
    assert worst < 1e-9  # measured 2e-15
    worst_com, worst_body = kinematics_disagreement(robot, samples=10, seed=25)
    assert worst_com < 1e-9 and worst_body < 1e-9


def test_pinocchio_and_mujoco_agree_on_the_joint_space_mass_matrix(robot):
    # the upstream inertials are (pos, quat, diaginertia) and the armatures sit in default classes: both read them
    q = robot.random_q(np.random.default_rng(3))
    model, data = _mujoco_at(robot, q)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    pin.crba(robot.model, robot.data, q)
    upper = np.triu(robot.data.M)
    pin_m = upper + upper.T - np.diag(np.diag(upper))
    assert np.max(np.abs(pin_m[6:, 6:] - full[6:, 6:])) < 1e-9  # measured 2e-15 (armature included)


def test_mass_height_and_leg_length_match_the_published_figures(robot):
    assert robot.mass == pytest.approx(UPSTREAM_MASS, abs=1e-9)
    assert float(robot.mj_model.body_subtreemass[1]) == pytest.approx(UPSTREAM_MASS, abs=1e-9)
    assert robot.mass == pytest.approx(PUBLISHED_MASS, rel=0.08)  # 33.3 kg: the model is 4.7 % lighter
    height = standing_height(robot, robot.description.feet.left_sole_site)
    assert height == pytest.approx(PUBLISHED_HEIGHT, abs=0.03)  # 1.328 m: head sphere top above the sole
    q0 = robot.q([0, 0, 0], [1, 0, 0, 0], np.zeros(robot.n))
    hip, knee, ankle = (robot.frame_placement(robot.keypoint_frame(f"left_{k}"), q0)[0]
                        for k in ("hip", "knee", "ankle"))  # fmt: skip
    leg = float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
    assert leg == pytest.approx(PUBLISHED_LEG, abs=0.02)  # 0.606 m
    assert robot.description.extra["retarget"]["targets"]["keypoint_rms_m"] == pytest.approx(0.015 * leg / 0.20,
                                                                                            abs=1e-4)


def test_stand_keyframe_is_the_menagerie_home_pose_with_flat_soles_on_the_floor(robot):
    q = robot.pose_q("stand")
    for side in ("left", "right"):
        pos, rot = robot.frame_placement(f"{side}_foot", q)
        assert pos[2] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(rot, np.eye(3), atol=1e-12)
    model = robot.mj_model
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand")
    assert np.allclose(model.key_qpos[key], robot.mj_qpos(q), atol=1e-12)
    assert np.allclose(model.key_ctrl[key], q[7:], atol=1e-12)
    joints = dict(zip(robot.joint_names, q[7:], strict=True))  # upstream/scene_mjx.xml keyframe "home"
    assert (joints["left_hip_pitch_joint"], joints["left_knee_joint"], joints["left_ankle_pitch_joint"]) == (
        -0.1, 0.3, -0.2)
    assert (joints["right_elbow_joint"], joints["right_shoulder_roll_joint"]) == (1.28, -0.2)


def test_only_primitive_geoms_all_visible_and_contacts_only_through_explicit_pairs(robot):
    model = robot.mj_model
    primitives = {int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_BOX)}
    robot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    assert len(robot_geoms) == 27 and model.nmesh == 0
    for g in robot_geoms:
        assert int(model.geom_type[g]) in primitives
        assert model.geom_group[g] <= 2 and model.geom_rgba[g, 3] == 1.0  # rendered by default
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    pairs = {frozenset((model.geom(int(model.pair_geom1[p])).name, model.geom(int(model.pair_geom2[p])).name))
             for p in range(model.npair)}
    feet = robot.description.feet
    assert {frozenset((feet.left_sole_geom, "floor")), frozenset((feet.right_sole_geom, "floor"))} <= pairs
    floor = {next(iter(p - {"floor"})) for p in pairs if "floor" in p}
    assert not {g for g in floor if "_foot" in g} - {feet.left_sole_geom, feet.right_sole_geom}  # no foot capsules


@pytest.fixture(scope="module")
def standing(robot):
    return stand(robot)


def test_the_stand_keyframe_stands_10_s_under_the_position_servos(standing):
    sim, z0, states, heights, sole_moves = standing
    assert sim.time == pytest.approx(10.0, abs=1e-9)
    assert np.max(np.abs(heights - z0)) < 0.003  # measured 1.6 mm (knee and ankle servos sag, the soles settle)
    assert all(s.left and s.right for s in states)
    assert not any(s.other_ground_contact for s in states)
    assert np.max(np.abs(sole_moves)) < 0.002  # the soles do not slide: measured 0.4 mm
    up = sim.data.xmat[sim.model.body("pelvis").id].reshape(3, 3)[:, 2]
    assert up[2] > np.cos(0.05)  # upright within 3 degrees: measured 1.1 degrees (ankles sag 0.026 rad)


def test_zmp_stays_inside_the_support_polygon_and_the_contacts_carry_the_weight(standing, robot):
    sim, _, states, _, _ = standing
    margins = np.array([s.margin for s in states])
    assert np.all(np.isfinite(margins)) and margins.min() > 0.03  # measured 46 mm
    force, fz = np.zeros(6), 0.0
    for i in range(sim.data.ncon):
        mujoco.mj_contactForce(sim.model, sim.data, i, force)
        fz += force[0]
    assert fz == pytest.approx(robot.mass * 9.81, rel=0.01)
    assert np.allclose(sim.contact_state().zmp, sim.com()[:2], atol=5e-4)


def test_generator_reproduces_the_committed_files(tmp_path: Path):
    subprocess.run([sys.executable, str(G1 / "generate.py"), "-o", str(tmp_path)], check=True, capture_output=True)
    for name in ("g1.xml", "scene.xml", "robot.toml"):
        assert (tmp_path / name).read_text() == (G1 / name).read_text(), f"{name} differs from generate.py's"


def test_the_licence_and_notice_sit_beside_the_model_and_name_the_converted_commit():
    notice = (G1 / "NOTICE").read_text()
    assert "unitree_g1/g1_mjx.xml    at commit cfd91c5605e90f0b77860ae2278ff107366acc87" in notice
    for licence in (G1 / "LICENSE", G1 / "upstream" / "LICENSE"):
        text = licence.read_text()
        assert "BSD 3-Clause License" in text and '("Unitree Robotics")' in text
    assert "cfd91c5605e90f0b77860ae2278ff107366acc87" in (G1 / "g1.xml").read_text()
