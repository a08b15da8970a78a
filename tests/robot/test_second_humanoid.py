"""A second humanoid, ``kid`` (models/kid), loads, stands and is retargeted with no code change.

"A robot is data, not code": kid has other proportions than HOAP-2 (1.0 m, 20 kg, 0.25 m thigh and
shank, longer arms, narrower hips), another DoF count (20: legs yaw-roll-pitch hips, 3-DoF arms, 2-DoF
waist, no neck) and another hip joint order, and goes through the same loader, simulator and
retargeter as HOAP-2.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pipeline.robot import available_robots, load_robot
from pipeline.robot.simulation import Simulation
from pipeline.stages import StageContext
from pipeline.testing import kinematics_disagreement, standing_height
from plugins.bvh_ingest import BvhIngester
from plugins.c3d_ingest import C3dIngester
from plugins.mujoco_execute._kinematic_replay import replay_kinematic
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import REPO, clip

KID = REPO / "models" / "kid"
MASS = 20.0  # kg, models/kid/README.md
LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM = ("shoulder_pitch", "shoulder_roll", "elbow")
CLIPS = {"bvh_walk": (BvhIngester, clip("cmu_12_01_walk.bvh")),
         "pig_walk": (C3dIngester, clip("btk_pig_fullbody_walk.c3d"))}
# Bounds from what was measured (BVH / PiG: RMS 2.01 / 2.79 cm, penetration 2.47 / 2.56 mm, skate 0.05 /
# 0.14 mm/frame, root ratio 0.636 / 0.625), with some slack. HOAP-2 meets 1.5 cm; errors in metres grow
# with the robot (kid's legs are 2.5 times HOAP-2's), and kid's arms have no shoulder yaw.
RMS_BOUND = {"bvh_walk": 0.025, "pig_walk": 0.035}
PENETRATION_BOUND_MM = 5.0  # the kid robot.toml target (HOAP-2 2 mm scaled by leg length)


@pytest.fixture(scope="module")
def robot():
    return load_robot("kid")


def test_kid_is_found_next_to_hoap2():
    assert {"hoap2", "kid"} <= set(available_robots())


def test_20_joints_in_the_declared_order(robot):
    legs = [f"{s}_{j}" for s in "lr" for j in LEG]
    arms = [f"{s}_{j}" for s in "lr" for j in ARM]
    assert robot.n == 20
    assert robot.joint_names == (*legs, "waist_yaw", "waist_pitch", *arms)
    assert np.all(robot.lower < robot.upper)
    model = robot.mj_model  # checks MuJoCo's joint order against Pinocchio's
    assert model.nu == 20
    assert all(model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT for a in range(model.nu))
    assert {model.actuator(a).name for a in range(model.nu)} == set(robot.joint_names)


def test_mass_and_height(robot):
    assert robot.mass == pytest.approx(MASS, abs=1e-9)
    model = robot.mj_model
    assert float(model.body_subtreemass[1]) == pytest.approx(MASS, abs=1e-9)
    assert standing_height(robot) == pytest.approx(1.0, abs=0.01)


def test_pinocchio_and_mujoco_agree_on_com_and_every_body(robot):
    worst_com, worst_body = kinematics_disagreement(robot, samples=20)
    assert worst_com < 1e-9
    assert worst_body < 1e-9


def test_stand_pose_flat_soles_on_the_ground_arms_down_and_matches_the_keyframe(robot):
    q = robot.pose_q("stand")
    for side in "lr":
        pos, rot = robot.frame_placement(f"{side}_sole", q)
        assert pos[2] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(rot, np.eye(3), atol=1e-12)
        hand, _ = robot.frame_placement(f"{side}_hand", q)
        shoulder, _ = robot.frame_placement(f"{side}_shoulder_site", q)
        assert hand[2] < shoulder[2] - 0.35
    knee = robot.joint_names.index("l_knee")
    assert 0.2 < q[7 + knee] < 0.6  # slight knee bend
    model = robot.mj_model
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand")
    assert np.allclose(model.key_qpos[key], robot.mj_qpos(q), atol=1e-12)
    assert np.allclose(model.key_ctrl[key], q[7:], atol=1e-12)


def test_generator_reproduces_the_committed_files(tmp_path: Path):
    subprocess.run([sys.executable, str(KID / "generate.py"), "-o", str(tmp_path)], check=True,
                   capture_output=True)
    for name in ("kid.xml", "robot.toml"):
        assert (tmp_path / name).read_text() == (KID / name).read_text(), f"{name} differs from generate.py's"


# -- standing ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def standing(robot):
    sim = Simulation(robot, timestep=0.001)
    sim.reset(robot.pose_q("stand"))
    z0 = float(sim.data.qpos[2])
    states, heights = [], []
    for step in range(3000):
        sim.step()
        if step % 10 == 0:
            states.append(sim.contact_state())
            heights.append(float(sim.data.qpos[2]))
    return sim, z0, states, np.array(heights)


def test_stands_3_s_at_1_ms(standing):
    sim, z0, states, heights = standing
    assert sim.timestep == 0.001
    assert sim.time == pytest.approx(3.0, abs=1e-9)
    assert np.max(np.abs(heights - z0)) < 0.005  # measured 0.51 mm
    assert all(s.left and s.right for s in states)
    assert not any(s.other_ground_contact for s in states)


def test_zmp_stays_inside_the_support_polygon(standing):
    _, _, states, _ = standing
    margins = np.array([s.margin for s in states])
    assert np.all(np.isfinite(margins))
    assert margins.min() > 0.02  # measured 61 mm


def test_contact_forces_carry_the_weight(standing, robot):
    sim, _, _, _ = standing
    force = np.zeros(6)
    fz = 0.0
    for i in range(sim.data.ncon):
        mujoco.mj_contactForce(sim.model, sim.data, i, force)
        fz += force[0]
    assert fz == pytest.approx(robot.mass * 9.81, rel=0.01)
    assert np.allclose(sim.contact_state().zmp, sim.com()[:2], atol=5e-4)


# -- retargeting ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def retargeted():
    out = {}
    for name, (cls, path) in CLIPS.items():
        motion = cls(cls.Config(plot=False)).read(path, StageContext())
        out[name] = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="kid"))
    return out


@pytest.mark.parametrize("clip", list(CLIPS))
def test_retargets_within_limits_with_feet_locked(retargeted, robot, clip):
    traj = retargeted[clip]
    report = traj.report
    assert traj.robot == "kid"
    assert traj.joint_pos.shape[1] == 20 and traj.joint_names == robot.joint_names
    assert np.all(np.isfinite(traj.joint_pos))
    assert report["joint_limit_violations"] == 0
    assert np.all(traj.joint_pos >= robot.lower - 1e-9) and np.all(traj.joint_pos <= robot.upper + 1e-9)
    assert report["joint_velocity_peak_rad_s"] <= robot.description.velocity_limit + 1e-6
    assert report["foot_skate_mean_mm"] <= 5.0
    assert report["penetration_max_mm"] <= PENETRATION_BOUND_MM
    assert report["keypoint_rms_m"] <= RMS_BOUND[clip]


@pytest.mark.parametrize("clip", list(CLIPS))
def test_root_ratio_is_kid_leg_over_human_leg(retargeted, clip):
    report = retargeted[clip].report
    ratios = report["segment_ratios"]
    legs = [f"{s}_hip->{s}_knee" for s in ("left", "right")] + [f"{s}_knee->{s}_ankle" for s in ("left", "right")]
    human_legs = sum(0.25 / ratios[k] for k in legs)  # kid's thigh and shank are 0.25 m
    assert report["root_ratio"] == pytest.approx(4 * 0.25 / human_legs, rel=1e-9)
    assert 0.55 < report["root_ratio"] < 0.72  # measured 0.636 (BVH), 0.625 (PiG)


@pytest.mark.parametrize("clip", list(CLIPS))
def test_kinematic_replay_in_mujoco_keeps_a_foot_on_the_ground(retargeted, robot, clip):
    # Measured 0.977 (BVH), 1.0 (PiG). The BVH walk has 9 frames where the stance detector (absolute
    # human-side thresholds) finds neither foot in stance; scaled to kid, the soles float 2-17 mm there,
    # above the replay's 2 mm contact tolerance (HOAP-2: 0-6 mm).
    stats = replay_kinematic(retargeted[clip], robot).summary_stats
    assert stats["feet_on_ground_fraction"] >= 0.97
    assert stats["penetration_max_mm"] <= PENETRATION_BOUND_MM
