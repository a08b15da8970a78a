"""Issue #24: the fast punch controller (one kinematic pass, closed-form damped solves) gives today's episodes.

The reference figures below were printed by the SVD-based controller of commit 23d936f (before the change), for
a full default episode with the CoM held still (action 0), through the speed filter and through the closed ZMP
loop. The normal equations equal the SVD pseudo-inverses up to rounding, so they agree to ~1e-13 here; 1e-9 leaves
room for other BLAS builds, not for a change in the maths.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.double_support import com_jacobian_double_support, sole_frames
from pipeline.control.pseudo_inverse import gram_pinv, weighted_pinv
from pipeline.errors import ConfigError
from pipeline.robot import load_robot
from plugins.punch.controller import PunchController, SpaceBasis, hand_relative
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.kinematics import PunchKinematics
from plugins.punch.options import ControlConfig, PunchEnvConfig, PunchMotionConfig
from plugins.punch.punch_arm import punch_arm

RECORDED = {  # (return, ball momentum [kg m/s]) of the SVD controller, commit 23d936f
    "filter": (3.5302200448170113, 0.037362062908452225),
    "zmp": (3.3307773312395583, 0.03525096641780908),
}


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


@pytest.mark.parametrize("mode", ["filter", "zmp"])
def test_a_full_episode_gives_the_recorded_return_and_momentum(robot, mode):
    env = PunchEnv(robot, PunchEnvConfig(com_control=mode))
    ret = run_episode(env, lambda x: 0.0)
    want_ret, want_momentum = RECORDED[mode]
    assert ret == pytest.approx(want_ret, rel=1e-9)
    assert env.ball_momentum == pytest.approx(want_momentum, rel=1e-9)
    assert env.hit_time == pytest.approx(3.905) and not (env.fell or env.jumped)


def test_the_single_pass_kinematics_are_the_robot_helpers_bit_for_bit(robot):
    kin = PunchKinematics(robot, punch_arm(robot).hand_frame)
    frames = sole_frames(robot)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = robot.random_q(rng)
        kin.update(q)
        hand, j_hand = hand_relative(robot, q)
        assert np.array_equal(kin.j_support, robot.frame_jacobian(frames["right"], q))
        assert np.array_equal(kin.j_other, robot.frame_jacobian(frames["left"], q))
        assert np.array_equal(kin.com, robot.com(q)) and np.array_equal(kin.j_com, robot.com_jacobian(q))
        assert np.array_equal(kin.hand, hand) and np.array_equal(kin.j_hand, j_hand)


@pytest.mark.parametrize("rows", [3, 6])
@pytest.mark.parametrize("damping", [0.0, 1e-4])
def test_the_normal_equations_give_the_svd_pseudo_inverse(rows, damping):
    rng = np.random.default_rng(rows)
    j = rng.standard_normal((rows, 21))
    w = rng.uniform(0.5, 100.0, 21)
    want = weighted_pinv(j, w, damping)
    assert np.allclose(gram_pinv(j, 1.0 / w, damping), want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert np.allclose(gram_pinv(j, None, damping), weighted_pinv(j, None, damping), atol=1e-12)


def test_rank_deficient_or_tall_jacobians_take_the_svd_path():
    rng = np.random.default_rng(2)
    deficient = rng.standard_normal((3, 21))
    deficient[2] = deficient[0]
    tall = rng.standard_normal((6, 4))
    for j in (deficient, tall):
        assert np.array_equal(gram_pinv(j), weighted_pinv(j))


def _reference_rates(ctrl, t, speed):
    """q̇ of the controller's filter mode from the checked, SVD-based public functions (the pre-#24 code path)."""
    robot, s, q = ctrl.robot, ctrl.settings, ctrl.q
    ds = com_jacobian_double_support(robot, q, ctrl.com_weights, support="right")
    com_vel = ctrl.line * speed + s.com_gain * (ctrl.com_ref - robot.com(q))
    jp = weighted_pinv(ds.constrained, ds.weights, s.damping)
    qd1 = jp @ com_vel
    proj = ds.projector @ (np.eye(robot.n) - jp @ ds.constrained)
    r, j_ra = hand_relative(robot, q)
    ref, ref_dot = ctrl.punch.reference(t)
    hand_vel = np.array([ref_dot, 0.0, 0.0]) + s.hand_gain * (np.array([ref, ctrl.hand0[1], ctrl.hand0[2]]) - r)
    k = weighted_pinv(j_ra @ proj, ctrl.arm_weights, s.damping) @ (hand_vel - j_ra @ qd1)
    return qd1 + proj @ k


def test_joint_rates_match_the_svd_controller_away_from_the_start_pose(robot):
    env = PunchEnv(robot, PunchEnvConfig())
    ctrl = PunchController(robot, ControlConfig(), PunchMotionConfig())
    rng = np.random.default_rng(4)
    q = np.array(env.q0)
    q[7:] += 0.05 * rng.standard_normal(robot.n)
    ctrl.reset(q)
    ctrl.com_ref = ctrl.com_ref + np.array([0.01, -0.005, 0.0])
    for t, speed in ((1.0, 0.1), (3.7, -0.05)):
        qd, v = ctrl.joint_rates(t, speed)
        want = _reference_rates(ctrl, t, speed)
        assert np.allclose(qd, want, rtol=0, atol=1e-10 * np.abs(want).max())
        assert np.array_equal(v[6:], qd)
        base = com_jacobian_double_support(robot, ctrl.q, ctrl.com_weights, support="right").base
        assert np.allclose(v[:6], base @ qd, rtol=0, atol=1e-10 * np.abs(v[:6]).max())


def test_bad_weights_are_refused_when_the_controller_is_built(robot):
    with pytest.raises(ConfigError, match=r"^arm_body_cost = 0\.0: must be > 0"):
        ControlConfig(arm_body_cost=0.0)
    with pytest.raises(ConfigError, match=r"^damping = -1\.0: must be >= 0"):
        ControlConfig(damping=-1.0)


def _random_space(robot):
    """A seeded 12-dimensional orthonormal basis with zero right-arm rows, the mean the stand pose."""
    arm = np.array([n in punch_arm(robot).joints for n in robot.joint_names])
    w = np.random.default_rng(3).standard_normal((robot.n, 12))
    w[arm] = 0.0
    return SpaceBasis(basis=np.linalg.svd(w, full_matrices=False)[0], mean=np.array(robot.pose_q("stand")[7:]))


def test_a_feature_space_episode_gives_the_recorded_return_and_momentum(robot):
    # through the speed filter, as recorded (the closed ZMP loop became the default after, commit 07771cb)
    env = PunchEnv(robot, PunchEnvConfig(com_control="filter"), _random_space(robot))
    ret = run_episode(env, lambda x: 0.0)
    # Recorded after body joints at their limits became equality constraints (they were clipped, which moved the
    # body out of span(W); before that change: return 3.236831600247414, momentum 0.03425640662144413, SVD
    # controller at commit 23d936f). Here waist_pitch and l_elbow reach their limits in 47 control steps.
    assert ret == pytest.approx(1.2581013165198542, rel=1e-9)
    assert env.ball_momentum == pytest.approx(0.013313687569949243, rel=1e-9)
    assert env.space is not None


def test_a_body_joint_at_its_limit_is_held_so_the_body_never_leaves_the_feature_space(robot):
    """The seeded space drives waist_pitch and l_elbow into their limits: they are held (not clipped), so every
    target stays in span(W) while the arm, outside the space, still punches."""
    space = _random_space(robot)
    env = PunchEnv(robot, PunchEnvConfig(com_control="filter"), space)
    run_episode(env, lambda x: 0.0, record=True)
    rec = env.record
    assert rec is not None
    arm = np.array([n in punch_arm(robot).joints for n in robot.joint_names])
    targets = np.asarray(rec.targets)
    body = np.where(arm, 0.0, targets - targets[0])
    assert space.residual(body) < 1e-9
    lo, hi = robot.lower + ControlConfig().limit_margin, robot.upper - ControlConfig().limit_margin
    assert np.all(targets >= lo - 1e-12) and np.all(targets <= hi + 1e-12)
    near = (targets[:, ~arm] - lo[~arm] < 0.01) | (hi[~arm] - targets[:, ~arm] < 0.01)
    assert near.any()  # the test means something: some body joint does come close to a limit
    assert np.ptp(targets[:, arm], axis=0).max() > 0.05
