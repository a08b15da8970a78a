"""Issue #24: the faster playback (targets interpolated a block at a time, held targets stepped in one call, the
hull and distance on Python floats, the scene not parsed again) gives the same rollouts as before.

The figures were printed by the executor of commit 23d936f, before the change, for the same trajectories; the
new code does the same floating-point operations, so they agree exactly (rel=1e-12 only tolerates a different
libm or BLAS build).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.control.support import convex_hull, signed_distance
from pipeline.robot import load_robot
from pipeline.robot.playback import interpolate, interpolate_many
from pipeline.stages import StageContext
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig

RECORDED = {  # commit 23d936f: (tracking_rms_rad, min_support_margin_m, fall_time_s, Σ com, Σ joint_pos, Σ margin, n)
    "wave": (0.014639231947847643, 3.138548465752958e-06, None, 73.64283381231145, 889.436039568569,
             5.331915916715468, 301),
    "fall": (0.01631099985610195, -3.1913194933658523e-06, 2.33, 68.34527421432237, 810.0518897716083,
             3.8737940736538996, 234),
    "hold": (0.00420901873780426, 0.03383849282143489, None, 49.098326173335536, 628.7801513378337,
             7.749192551371385, 201),
}


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def trajectory(robot, fall=False, seconds=3.0, rate=30.0):
    """The stand pose with both arms waving (seeded), optionally bending forward until it falls."""
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    t = np.arange(int(seconds * rate) + 1) / rate
    q = np.tile(joints, (len(t), 1))
    rng = np.random.default_rng(5)
    for j, name in enumerate(robot.joint_names):
        if "shoulder" in name or "elbow" in name:
            q[:, j] += 0.4 * np.sin(2 * np.pi * (0.7 + rng.uniform()) * t + rng.uniform(0, 6))
    if fall:
        q[:, robot.joint_names.index("waist_pitch")] = np.linspace(0, 1.5, len(q))
    return RobotTrajectory(robot="hoap2", joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (len(t), 1)), base_quat=np.tile(quat, (len(t), 1)),
                           joint_pos=np.clip(q, robot.lower, robot.upper))


@pytest.mark.parametrize("case", ["wave", "fall", "hold"])
def test_a_dynamic_playback_gives_the_recorded_figures(robot, case):
    item = None if case == "hold" else trajectory(robot, fall=case == "fall")
    cfg = MujocoExecutorConfig(plot=False, duration=2.0)
    rollout = MujocoExecutor(cfg).execute(item, StageContext(show_progress=False))
    stats = rollout.summary_stats
    rms, margin, fall_time, com, joints, margins, n = RECORDED[case]
    assert len(rollout.time) == n and stats["fall_time_s"] == fall_time
    assert stats["tracking_rms_rad"] == pytest.approx(rms, rel=1e-12)
    assert stats["min_support_margin_m"] == pytest.approx(margin, rel=1e-9)
    assert float(np.sum(rollout.com)) == pytest.approx(com, rel=1e-12)
    assert float(np.sum(rollout.joint_pos)) == pytest.approx(joints, rel=1e-12)
    assert float(np.nansum(rollout.support_margin)) == pytest.approx(margins, rel=1e-12)


def test_the_kinematic_replay_gives_the_recorded_figures(robot):
    rollout = MujocoExecutor(MujocoExecutorConfig(plot=False, mode="kinematic")).execute(
        trajectory(robot), StageContext(show_progress=False))
    assert float(np.sum(rollout.com)) == pytest.approx(22.431494869739623, rel=1e-12)
    assert float(np.nansum(rollout.support_margin)) == pytest.approx(3.6045783409529255, rel=1e-12)
    assert rollout.summary_stats["com_over_support_fraction"] == 1.0


def test_interpolating_all_steps_at_once_is_the_per_step_interpolation():
    rng = np.random.default_rng(0)
    times = np.array([0.0, 0.1, 0.1, 0.25, 0.4])  # a repeated time: a zero-length span
    values = rng.standard_normal((5, 7))
    ts = np.concatenate([rng.uniform(-0.1, 0.5, 200), times])
    many = interpolate_many(times, values, ts)
    assert all(np.array_equal(many[i], interpolate(times, values, float(t))) for i, t in enumerate(ts))
    assert np.array_equal(many[-1], values[-1]) and np.array_equal(many[0 + 200], values[0])


def test_the_float_hull_and_distance_agree_with_numpy_geometry():
    rng = np.random.default_rng(1)
    for _ in range(200):
        pts = np.round(rng.standard_normal((8, 2)), 1)  # rounding: repeated and collinear points
        hull = convex_hull(pts)
        edges = np.roll(hull, -1, axis=0) - hull
        rel = pts[:, None, :] - hull[None]
        cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
        assert np.all(cross >= -1e-12)  # every point inside or on the CCW hull
        nxt = np.roll(edges, -1, axis=0)
        assert np.all(edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0] > 0)  # strictly convex: no collinear vertex
        p = rng.standard_normal(2)
        inside = bool(np.all(edges[:, 0] * (p[1] - hull[:, 1]) - edges[:, 1] * (p[0] - hull[:, 0]) >= 0))
        d = signed_distance(p, hull)
        assert (d >= 0) == inside
        seg_t = np.clip(np.einsum("ij,ij->i", p - hull, edges) / np.einsum("ij,ij->i", edges, edges), 0, 1)
        assert abs(d) == pytest.approx(np.linalg.norm(hull + seg_t[:, None] * edges - p, axis=1).min(), rel=1e-12)
