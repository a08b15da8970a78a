"""The closed ZMP loop of ch. 4.3 in the punch (plugins.punch.com_loop): the pendulum model exactly, then MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.com_pid import ComZmpPid
from pipeline.errors import ConfigError
from pipeline.robot import load_robot
from plugins.punch import PunchEnvConfig
from plugins.punch.com_loop import ZmpComLoop
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import ZmpLoopConfig
from plugins.punch.plots import plot_com_reference

DT = 0.005
HEIGHT = 0.2


def _drive(loop: ZmpComLoop, actions, zmp=None):
    """Commanded CoM, objective ZMP and the measured ZMP fed in, per step."""
    s, p_o, fed = [loop.command], [], []
    for i, a in enumerate(actions):
        z = None if zmp is None else zmp(i, loop)
        loop.step(a, z)
        s.append(loop.command)
        p_o.append(loop.objective)
        fed.append(loop.objective if z is None else z)
    return np.array(s), np.array(p_o), np.array(fed)


def test_without_a_measured_error_the_commanded_com_is_the_pendulum_on_the_objective_zmp():
    """Eq. 4.3 with e = 0: the command's cart-table ZMP s − s̈/ω² (central differences, eq. B.9) *is* the
    objective ZMP at every step; the CoM settles on the reference and the objective ZMP stays in its range."""
    loop = ZmpComLoop(ZmpLoopConfig(), HEIGHT, DT, com_range=0.03)
    actions = [0.0] * 20 + [0.05] * 40 + [0.0] * 600  # 1 cm along the line in 0.2 s
    s, p_o, _ = _drive(loop, actions)
    w2 = loop.omega**2
    cart_table = s[1:-1] - (s[2:] - 2 * s[1:-1] + s[:-2]) / (w2 * DT**2)
    assert np.max(np.abs(cart_table - p_o[1:])) < 1e-12
    assert loop.reference == pytest.approx(0.01)
    assert s[-1] == pytest.approx(0.01, abs=1e-5)
    assert np.max(np.abs(p_o)) <= loop.settings.zmp_range
    assert p_o[21] < s[21] - 1e-4 and p_o[60] > s[60] + 1e-4  # ZMP behind to start forward, ahead to stop


@pytest.mark.parametrize("k", [1.0, 0.5])
def test_a_measured_zmp_error_accelerates_the_com_by_omega2_k_e(k):
    """Eq. 4.3: s̈ = ω² ((s − p_o) + k (p − p_o)); a ZMP measured 4 mm ahead of the objective adds ω² k e."""
    loop = ZmpComLoop(ZmpLoopConfig(zmp_feedback=k), HEIGHT, DT, com_range=0.03)
    offset = 0.004
    s, p_o, fed = _drive(loop, [0.0] * 40, zmp=lambda i, lp: lp.objective + offset)
    w2 = loop.omega**2
    accel = (s[2:] - 2 * s[1:-1] + s[:-2]) / DT**2
    expected = w2 * ((s[1:-1] - p_o[1:]) + k * (fed[1:] - p_o[1:]))
    assert np.allclose(accel, expected, atol=1e-9)
    assert accel[0] > 0  # the first step: s = p_o = 0, so only the measured error acts


def test_bad_loop_settings_are_refused():
    with pytest.raises(ConfigError, match=r"^zmp_range = 0\.0: must be > 0$"):
        ZmpLoopConfig(zmp_range=0.0)
    with pytest.raises(ConfigError, match="com_control"):
        PunchEnvConfig(com_control="pid")  # type: ignore[arg-type]


def _lean(x):
    t = x[1]
    return 0.0 if t < 1.5 else (-0.01 if t < 3.3 else 0.05)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def test_in_mujoco_the_compensation_pulls_the_measured_zmp_onto_the_objective(robot, tmp_path):
    """A gentle lean back then forward, through the closed loop: ground contact kept, the ball hit, and the
    printed compensation (k = 1) at least 1.5× closer to the objective ZMP (RMS) than the pendulum model
    alone (k = 0). Measured: 3.8 mm vs 7.7 mm."""
    rms = {}
    for k in (0.0, 1.0):
        env = PunchEnv(robot, PunchEnvConfig(com_control="zmp", zmp_loop=ZmpLoopConfig(zmp_feedback=k)))
        run_episode(env, _lean, record=True)
        assert not (env.jumped or env.fell) and env.hit_time is not None and env.ball_momentum > 0.03
        rec = env.record
        assert rec is not None
        t = np.array(rec.t)
        rms[k] = rec.zmp_tracking_rms(0.3, env.hit_time)
        if k == 1.0:
            line_com = (np.array(rec.com) - env._com0) @ env.controller.line
            assert line_com[np.searchsorted(t, 3.3)] == pytest.approx(-0.018, abs=0.006)  # the reference
            assert min(m for tt, m in zip(t, rec.margin, strict=True) if tt < env.hit_time) > 0.0
            assert plot_com_reference(rec, tmp_path / "com_reference.png").stat().st_size > 10_000
    print(f"\nZMP tracking error RMS: model only {rms[0.0] * 1000:.1f} mm, compensated {rms[1.0] * 1000:.1f} mm")
    assert rms[1.0] * 1.5 < rms[0.0]


def test_standing_still_through_the_loop_gives_the_baseline_punch(robot):
    """The zero policy through the closed loop (the default): the robot stands, and the punch is within 10 % of the
    open-loop baseline through the filter (the loop only answers the punch's own ZMP disturbance)."""
    base = PunchEnv(robot, PunchEnvConfig(com_control="filter"))
    run_episode(base, lambda x: 0.0)
    env = PunchEnv(robot, PunchEnvConfig())
    assert env.settings.com_control == "zmp"
    run_episode(env, lambda x: 0.0)
    assert not (env.jumped or env.fell)
    assert env.ball_momentum == pytest.approx(base.ball_momentum, rel=0.1)


def test_a_policy_learnt_through_the_filter_option_replays_through_it():
    """The filter, no longer the default, stays an option: the learner records ``com_control = "filter"`` and its
    PGPE σ in the policy, the executor rebuilds the filter from them, so the replayed punch is the learner's final
    evaluation to the bit (the default ZMP loop's replay: test_punch_config)."""
    from pipeline.stages import StageContext
    from plugins.punch import PunchExecutor, PunchLearner, PunchLearnerConfig
    from plugins.punch.options import PgpeConfig, PunchMotionConfig

    env = PunchEnvConfig(com_control="filter", duration=1.7, motion=PunchMotionConfig(start=1.0), reward_bias=0.0)
    cfg = PunchLearnerConfig(episodes=2, plot=False, checkpoint_every=0, env=env, pgpe=PgpeConfig(sigma=0.05))
    policy = PunchLearner(cfg).learn(None, StageContext(seed=3, show_progress=False))
    assert policy.config["env"]["com_control"] == "filter" and policy.config["pgpe"]["sigma"] == 0.05
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(
        policy, StageContext(show_progress=False))
    assert rollout.summary_stats["ball_momentum_kg_m_s"] == policy.config["learned_momentum"]
    assert rollout.summary_stats["hit_time_s"] is not None


def test_the_float_pid_is_com_zmp_pid_bit_for_bit():
    """The loop's PID on Python floats (issue #24: no per-step arrays) gives ComZmpPid.advance's objective ZMP
    exactly, clipping and anti-windup included, over random actions and measured ZMPs that drive it into its
    limits."""
    loop = ZmpComLoop(ZmpLoopConfig(), HEIGHT, DT, com_range=0.03)
    r = loop.zmp_range
    pid = ComZmpPid(*loop.gains, DT, zmp_limits=(np.array([-r]), np.array([r])), anti_windup=True)
    pid.reset(np.zeros(1))
    rng = np.random.default_rng(8)
    clipped = 0
    for i in range(600):
        action = float(rng.uniform(-0.3, 0.3)) if i % 100 < 60 else 0.0
        measured = None if i % 7 == 0 else float(rng.normal(loop.objective, 0.01))
        reference = min(max(loop.reference + action * DT, -loop.com_range), loop.com_range)
        feedforward = action if -loop.com_range < reference < loop.com_range else 0.0
        velocity = (loop.command - loop.command_prev) / DT
        want = pid.advance(np.array([loop.command]), np.array([velocity - feedforward]), np.array([reference]))
        loop.step(action, measured)
        assert loop.objective == want[0]
        clipped += abs(loop.objective) == r
    assert clipped > 10  # the limits (and the anti-windup) were exercised
