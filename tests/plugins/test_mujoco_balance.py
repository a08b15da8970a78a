"""balance = "zmp" on the mujoco executor: retargeted walks, single-support holds, CoM/ZMP cross-checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.gait_metrics import travel
from pipeline.stages import StageContext
from pipeline.testing import rollout_com_zmp_disagreement
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig, ZmpConfig


def run(item, **cfg):
    return MujocoExecutor(MujocoExecutorConfig(plot=False, **cfg)).execute(item, StageContext())


def hold(traj: RobotTrajectory, frame: int, seconds: float = 2.0) -> RobotTrajectory:
    n = round(seconds * traj.rate) + 1

    def rep(a):
        return np.repeat(np.asarray(a)[frame:frame + 1], n, axis=0)

    return dataclasses.replace(traj, base_pos=rep(traj.base_pos), base_quat=rep(traj.base_quat),
                               joint_pos=rep(traj.joint_pos), fit_error=None)


# single-support frames of the walks whose held pose falls over under the plain servos (bvh_walk frame 0 stood
# once the retargeter kept the soles on the floor, #19; frame 80 falls)
SINGLE_SUPPORT = [("bvh_walk", 60), ("bvh_walk", 80), ("pig_walk", 60), ("pig_walk", 120)]


@pytest.mark.parametrize(("clip", "frame"), SINGLE_SUPPORT)
def test_single_support_pose_falls_without_and_stands_with_the_zmp_plan(walks, clip, frame):
    pose = hold(walks[clip], frame)
    off = run(pose, balance="off")
    assert off.fell
    on = run(pose, balance="zmp", lead_in=0.0)
    stats = on.summary_stats
    assert not on.fell, stats
    assert stats["zmp_inside_fraction"] >= 0.99  # all but the first samples, before the contacts settle
    assert np.min(on.support_margin[on.time > 0.1]) > 0.015  # measured 19.5 mm with [execute.zmp] margin = 20 mm
    assert stats["foot_slip_max_mm"] < 1.0  # measured 0.0 mm (off: 5.6–17.5 mm before falling)
    assert stats["balance_plan"]["com_shift_max_m"] > 0.001  # the plan really moved the CoM (1.6 mm at bvh 80)


def test_logged_com_and_zmp_agree_with_an_independent_computation_under_balance(walks):
    """CoM from Pinocchio on the logged states; ZMP from the cart-table model on the logged CoM."""
    robot = load_robot("hoap2")
    rollout = run(hold(walks["pig_walk"], 60), balance="zmp", lead_in=0.0)
    assert not rollout.fell
    com_err, zmp_p95 = rollout_com_zmp_disagreement(robot, rollout, keep=rollout.time > 0.5)
    assert com_err < 1e-9
    assert zmp_p95 < 0.0005  # m; measured 0.05 mm, standing on one foot of 62 mm × 94 mm


@pytest.mark.parametrize("clip", ["pig_walk", "bvh_walk"])
def test_retargeted_walk_plays_without_falling(walks, clip):
    """Issue #7: the retargeted walks play dynamically at the demonstration's timing, regenerated from their
    footsteps (balance = "footsteps", steps shortened to half, tests/plugins/test_mujoco_footsteps.py); the
    offline ZMP re-plan (balance = "zmp") still falls: the PiG walk 1.2 s into its 3.1 s, the BVH walk 1.3 s
    into its 4.4 s."""
    rollout = run(walks[clip], balance="footsteps", lead_in=1.0)
    assert not rollout.fell, rollout.summary_stats
    assert rollout.summary_stats["duration_s"] > walks[clip].n_frames / walks[clip].rate + 1.9
    assert run(walks[clip]).fell and run(walks[clip], balance="zmp").fell  # what the footsteps mode fixes


@pytest.mark.parametrize("clip", ["pig_walk", "bvh_walk"])
def test_walk_playback_reports_the_plan_and_gait_figures(walks, clip):
    traj = walks[clip]
    rollout = run(traj, balance="zmp")
    stats = rollout.summary_stats
    plan = stats["balance_plan"]
    assert stats["balance"] == "zmp" and stats["lead_in_s"] == 0.5 and stats["time_scale"] == 1.0
    assert plan["com_shift_solve_residual_max_m"] < 1e-4
    assert 0.005 < plan["com_shift_max_m"] < 0.06
    assert 0.0 < plan["servo_offset_max_rad"] < 0.15
    assert stats["reference_travel_m"] == pytest.approx(travel(traj.base_pos).tolist())
    assert stats["foot_slip_max_mm"] >= stats["foot_slip_mean_mm"] >= 0.0


def test_froude_time_scaling_uses_the_retarget_root_ratio(walks):
    traj = walks["pig_walk"]
    rollout = run(traj, time_scaling="froude")
    assert rollout.summary_stats["time_scale"] == pytest.approx(np.sqrt(traj.report["root_ratio"]))
    assert rollout.summary_stats["time_scaling"] == "froude"


def test_froude_without_a_root_ratio_is_refused(walks):
    traj = dataclasses.replace(walks["pig_walk"], report={})
    with pytest.raises(InputError, match=r"time_scaling = \"froude\" needs the retarget report's root_ratio"):
        run(traj, time_scaling="froude")


def test_bad_balance_settings_name_the_key(walks):
    with pytest.raises(InputError, match=r"\[execute.zmp\] margin = 0.05 m must be >= 0 and below half the sole"):
        run(walks["pig_walk"], balance="zmp", zmp=ZmpConfig(margin=0.05))
    short = hold(walks["pig_walk"], 0, seconds=0.05)
    with pytest.raises(InputError, match=r"balance = \"zmp\" needs a trajectory longer than 15 frames"):
        run(short, balance="zmp", lead_in=0.0)
    with pytest.raises(InputError, match=r"^time_scale = 0\.0: must be > 0$"):
        run(walks["pig_walk"], time_scale=0.0)
    with pytest.raises(InputError, match=r"^lead_in = -1\.0: must be >= 0$"):
        run(walks["pig_walk"], balance="zmp", lead_in=-1.0)


def test_deterministic(walks):
    a = run(hold(walks["bvh_walk"], 0, seconds=0.5), balance="zmp", lead_in=0.0)
    b = run(hold(walks["bvh_walk"], 0, seconds=0.5), balance="zmp", lead_in=0.0)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)
    np.testing.assert_array_equal(a.zmp, b.zmp)
