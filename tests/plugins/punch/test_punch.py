"""The ball-punching task of ch. 4.5: environment, CoM controller, punch in the null space, learner, executor."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pipeline.artifacts import FeatureSpace, Policy
from pipeline.control.double_support import com_jacobian_double_support
from pipeline.errors import ConfigError, InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.testing import check_artifact_roundtrip, check_deterministic, check_plugin_class
from plugins.punch import PunchEnvConfig, PunchExecutor, PunchLearner, PunchLearnerConfig
from plugins.punch.controller import PunchController, hand_relative, ready_pose, space_basis
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import BallConfig, ControlConfig, PunchMotionConfig
from plugins.punch.punch_arm import punch_arm
from plugins.punch.training import mean_action

from ...conftest import clip

SOLES = ("l_sole", "r_sole")


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


@pytest.fixture(scope="module")
def env(robot):
    return PunchEnv(robot, PunchEnvConfig())


def pin_com(robot, q):
    """The CoM straight from Pinocchio on fresh data (not through the controller's Robot helpers)."""
    data = robot.model.createData()
    return np.array(pin.centerOfMass(robot.model, data, q))


def soles(robot, q):
    return np.array([robot.frame_placement(s, q)[0] for s in SOLES])


def seeded(seed):
    rng = np.random.default_rng(seed)
    return lambda x: 0.01 * rng.standard_normal()


def test_an_episode_is_deterministic_under_a_seed(env):
    first = run_episode(env, seeded(3))
    q1, ball1 = env.sim.q(), env.sim.ball_pos()
    second = run_episode(env, seeded(3))
    assert first == second
    assert np.array_equal(q1, env.sim.q()) and np.array_equal(ball1, env.sim.ball_pos())
    assert env.state().shape == (2,)


def test_the_com_controller_moves_the_com_along_the_line_with_both_soles_fixed(robot):
    punch = PunchMotionConfig()
    ctrl = PunchController(robot, ControlConfig(), punch)
    q0 = ready_pose(robot, punch)
    ctrl.reset(q0)
    dt, speed = 0.005, 0.02
    for i in range(200):  # 1 s at +2 cm/s, before the punch starts
        ctrl.step(i * dt, speed, dt)
    moved = pin_com(robot, ctrl.q) - pin_com(robot, q0)
    line = ctrl.line
    assert np.allclose(line, [np.sin(np.pi / 3), np.cos(np.pi / 3), 0.0])
    assert line @ moved == pytest.approx(0.02, abs=5e-4)
    assert np.linalg.norm(moved - (line @ moved) * line) < 5e-4
    assert np.abs(soles(robot, ctrl.q) - soles(robot, q0)).max() < 2e-3


def test_in_mujoco_the_soles_stay_put_while_the_com_moves(robot):
    env = PunchEnv(robot, PunchEnvConfig(duration=1.5))
    env.reset(record=True)
    start = np.array([env.sim.sole_corners(s) for s in (0, 1)])
    while not env.done:
        env.step(0.02 if env.t < 1.0 else 0.0)
    end = np.array([env.sim.sole_corners(s) for s in (0, 1)])
    assert not (env.jumped or env.fell)
    assert np.abs(end - start).max() < 2e-3
    com = np.array(env.record.com)
    assert com[-1, 0] - com[0, 0] > 0.01  # moved forward along the line, measured in MuJoCo


def test_the_punch_tracks_r_ref_in_the_null_space_of_the_com_task(robot):
    punch = PunchMotionConfig()
    ctrl = PunchController(robot, ControlConfig(), punch)
    q0 = ready_pose(robot, punch)
    ctrl.reset(q0)
    qd, _ = ctrl.joint_rates(3.6, 0.0)  # punch under way, CoM commanded still
    ds = com_jacobian_double_support(robot, ctrl.q, ctrl.com_weights)
    assert np.linalg.norm(ds.constrained @ qd) < 1e-6  # CoM unaffected to first order
    assert np.linalg.norm(ds.constraint @ qd) < 1e-6  # other sole too
    r, j_ra = hand_relative(robot, ctrl.q)
    ref, ref_dot = punch.reference(3.6)
    wanted = ref_dot + ctrl.settings.hand_gain * (ref - r[0])  # feed-forward + feedback of the hand task
    assert (j_ra @ qd)[0] == pytest.approx(wanted, rel=0.02)
    dt, err, com_err = 0.005, 0.0, 0.0
    for i in range(round(4.2 / dt)):
        t = i * dt
        ctrl.step(t, 0.0, dt)
        err = max(err, abs(hand_relative(robot, ctrl.q)[0][0] - punch.reference(t + dt)[0]))
        com_err = max(com_err, float(np.linalg.norm(pin_com(robot, ctrl.q) - pin_com(robot, q0))))
    assert err < 2e-3 and com_err < 5e-4


def test_the_baseline_punch_hits_the_ball(env):
    ret = run_episode(env, lambda x: 0.0)
    print(f"\nbaseline (CoM held): ball momentum {env.ball_momentum:.4f} kg·m/s (dissertation 0.037), "
          f"hit at {env.hit_time} s, return {ret:.3f}")
    assert env.hit_time is not None and env.hit_time >= env.settings.motion.start
    assert abs(env.ball_momentum - 0.037) < 0.05 * 0.037  # the dissertation's baseline (the ball gap is set by it)
    assert not (env.jumped or env.fell)


def test_the_baseline_momentum_falls_as_the_ball_moves_away(robot):
    """The ball gap is what sets the baseline: nearer, the fist meets it at full speed; farther, past its peak."""
    momenta = []
    for gap in (0.01, 0.0175, 0.025):
        env = PunchEnv(robot, PunchEnvConfig(ball=BallConfig(gap=gap)))
        run_episode(env, lambda x: 0.0)
        momenta.append(env.ball_momentum)
    assert momenta[0] > momenta[1] > momenta[2] > 0.01


SMOKE = dict(episodes=4, plot=False, checkpoint_every=0)
EARLY_PUNCH = PunchEnvConfig(duration=1.7, motion=PunchMotionConfig(start=1.0), reward_bias=0.0)
"""The default task (the closed ZMP loop) with the punch 2.5 s earlier, t_a = 1 s, and eq. 4.26's 2.5 s moved with
it: the fist meets the ball (at 1.41 s) in 1.7 s of simulation instead of 4.2 s, for the learner's bookkeeping tests
(the ZMP loop costs more per episode than the filter did)."""


def learn(tmp=None, seed=7, duration=1.0, **kw):
    kw.setdefault("env", PunchEnvConfig(duration=duration))
    return PunchLearner(PunchLearnerConfig(**{**SMOKE, **kw})).learn(
        None, StageContext(seed=seed, extras_dir=tmp, show_progress=False))


@pytest.mark.parametrize("algorithm", ["pgpe", "actor_critic"])
def test_a_smoke_learning_run_is_deterministic(algorithm):
    policy = check_deterministic(lambda: learn(algorithm=algorithm, env=EARLY_PUNCH, keep_best=False))  # rewards
    assert isinstance(policy, Policy) and policy.learning_curve.shape == (4,)
    assert policy.theta.shape == (200,) and policy.config["theta_layout"]["actor"] == [0, 100]
    assert policy.algorithm == {"pgpe": "pgpe_symmetric", "actor_critic": "actor_critic_eq4.23"}[algorithm]
    assert np.any(policy.theta[:100] != 0)  # it learnt something
    other_seed = learn(algorithm=algorithm, seed=8, env=EARLY_PUNCH, keep_best=False)
    assert not np.array_equal(other_seed.theta, policy.theta)


@pytest.mark.parametrize("algorithm", ["pgpe", "actor_critic"])
def test_resuming_from_a_checkpoint_continues_the_same_run(tmp_path, algorithm):
    learn(tmp_path, episodes=2, checkpoint_every=1, algorithm=algorithm)
    resumed = learn(episodes=4, resume=str(tmp_path / "checkpoint.npz"), algorithm=algorithm)
    straight = learn(episodes=4, algorithm=algorithm)
    assert np.array_equal(resumed.learning_curve, straight.learning_curve)
    assert np.array_equal(resumed.theta, straight.theta)


def test_pgpe_pairs_are_mirror_perturbations_of_the_mean(robot):
    """Each pair of episodes runs θ = m ± ε: the mean's step is along ε, by the pair's return difference."""
    from pipeline.learning import PGPE

    pgpe = PGPE(3, sigma=0.1, alpha_mean=0.5, window=4, min_scale=1.0)
    eps = pgpe.sample(np.random.default_rng(0))
    step = pgpe.update(eps, 3.0, 1.0, [2.0, 2.0, 3.0, 1.0])
    assert np.allclose(step, 0.5 * eps * (3.0 - 1.0) / (2 * 1.0))  # the returns' std 0.71 < min_scale
    step = pgpe.update(eps, 1.0, 1.0, [0.0, 4.0, 1.0, 1.0])
    assert np.allclose(step, 0.0)  # equal returns: no gradient along ε
    with pytest.raises(ConfigError, match="even number"):
        learn(episodes=3)


def test_plugins_conform_and_the_policy_round_trips(tmp_path):
    check_plugin_class(PunchLearner)
    check_plugin_class(PunchExecutor)
    assert PunchExecutor.accepts == ("policy",)
    policy = learn(tmp_path / "extras", episodes=2, plot=True)
    assert {p.name for p in (tmp_path / "extras").iterdir()} >= {"learning_curve.png", "policy.png",
                                                                  "com_reference.png"}
    check_artifact_roundtrip(policy, tmp_path / "policy")
    rollout = PunchExecutor(PunchExecutor.Config(plot=False)).execute(policy, StageContext(show_progress=False))
    assert "ball_momentum_kg_m_s" in rollout.summary_stats and rollout.com.shape[1] == 3


def test_bad_inputs_are_refused(robot):
    with pytest.raises(InputError, match="needs a FeatureSpace"):
        PunchLearner(PunchLearnerConfig(use_space=True)).learn(object(), StageContext())  # type: ignore[arg-type]
    with pytest.raises(InputError, match="needs a FeatureSpace"):
        PunchLearner(PunchLearnerConfig(use_space=True)).learn(None, StageContext())
    bad = Policy(task="squat", algorithm="x", robot="hoap2", theta=np.zeros(2), learning_curve=np.zeros(1), seed=0)
    with pytest.raises(InputError, match="task 'punch'"):
        PunchExecutor().execute(bad, StageContext())
    with pytest.raises(InputError, match="checkpoint"):
        learn(resume=__file__)
    with pytest.raises(ConfigError, match=r"^gap = 0\.0: must be > 0 m"):
        learn(env=PunchEnvConfig(ball=BallConfig(gap=0.0)))


def test_the_gymnasium_wrapper_runs():
    from plugins.punch.gym_env import PunchGymEnv

    env = PunchGymEnv(PunchEnvConfig(duration=0.2))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    done, steps = False, 0
    while not done:
        obs, _reward, terminated, truncated, info = env.step(np.array([0.0]))
        done, steps = terminated or truncated, steps + 1
    assert steps == 4 and truncated and "ball_momentum" in info


# -- feature-space CoM control (ch. 5.5) ----------------------------------------------------------------------

KARATE = clip("cmu_135_02_karate_empi.c3d")


@pytest.fixture(scope="module")
def karate_space(robot):
    """PCA (numpy SVD) of the karate clip's first 600 frames retargeted to HOAP-2: all joints, M = 15."""
    from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
    from plugins.riley import RileyConfig, RileyRetargeter

    motion = C3dIngester(C3dIngesterConfig()).ingest(KARATE, StageContext())
    motion = dataclasses.replace(motion, markers=motion.markers[:600], valid=motion.valid[:600])
    traj = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext())
    q = traj.joint_pos
    _, _, vt = np.linalg.svd(q - q.mean(axis=0), full_matrices=False)
    m = 15
    return FeatureSpace(method="pca_svd", task="punch", joint_names=traj.joint_names, task_labels=("com",), dims=m,
                        components=vt[:m].T.copy(), offset=q.mean(axis=0), candidate_dims=np.array([m]),
                        manipulability=np.zeros((1, 1)), recon_error=np.zeros(1), rule="fixed M")


def test_the_feature_space_keeps_the_right_arm_out_and_follows_the_space_s_joint_names(robot, karate_space):
    basis = space_basis(robot, karate_space)
    arm = np.array([j in punch_arm(robot).joints for j in robot.joint_names])
    assert basis.basis.shape == (robot.n, 15) and np.abs(basis.basis[arm]).max() == 0.0
    assert np.allclose(basis.basis.T @ basis.basis, np.eye(15), atol=1e-10)
    order = np.arange(robot.n)[::-1]  # the same space with its rows in another order gives the same basis
    shuffled = dataclasses.replace(karate_space, joint_names=tuple(karate_space.joint_names[i] for i in order),
                                   components=karate_space.components[order], offset=karate_space.offset[order])
    other = space_basis(robot, shuffled)
    assert np.allclose(other.basis @ other.basis.T, basis.basis @ basis.basis.T, atol=1e-10)
    assert np.allclose(other.mean, karate_space.offset)
    with pytest.raises(InputError, match="share no joint"):
        space_basis(robot, dataclasses.replace(karate_space, joint_names=tuple(f"x{i}" for i in range(robot.n))))


def test_in_the_feature_space_the_com_follows_the_line_the_soles_stay_and_the_body_moves_in_span_w(robot,
                                                                                                 karate_space):
    punch = PunchMotionConfig()
    basis = space_basis(robot, karate_space)
    ctrl = PunchController(robot, ControlConfig(), punch, basis)
    q0 = ready_pose(robot, punch)
    ctrl.reset(q0)
    arm = np.array([j in punch_arm(robot).joints for j in robot.joint_names])
    dt, speed, line_err, hand_err = 0.005, 0.02, 0.0, 0.0
    for i in range(840):  # 1 s at +2 cm/s, then held through the punch (t_a = 3.5 s .. 4.2 s)
        t = i * dt
        ctrl.step(t, speed if i < 200 else 0.0, dt)
        moved = pin_com(robot, ctrl.q) - pin_com(robot, q0)
        line_err = max(line_err, float(np.linalg.norm(moved - (ctrl.line @ moved) * ctrl.line)))
        hand_err = max(hand_err, abs(hand_relative(robot, ctrl.q)[0][0] - punch.reference(t + dt)[0]))
        if i == 199:
            assert ctrl.line @ moved == pytest.approx(0.02, abs=5e-4)
    assert ctrl.line @ moved == pytest.approx(0.02, abs=5e-4)
    assert line_err < 5e-4 and hand_err < 2e-3  # the punch still runs, in the CoM task's null space
    assert np.abs(soles(robot, ctrl.q) - soles(robot, q0)).max() < 2e-3
    d = np.where(arm, 0.0, ctrl.q[7:] - q0[7:])
    assert np.abs(d).max() > 0.05  # the body did move ...
    assert basis.residual(d) < 1e-9  # ... and only inside span(W)
    assert np.abs(ctrl.q[7:] - q0[7:])[arm].max() > 0.05  # the arm moved outside it


def test_the_feature_space_learner_runs_in_mujoco_and_its_policy_replays(tmp_path, karate_space):
    cfg = PunchLearnerConfig(episodes=4, env=PunchEnvConfig(duration=1.5), plot=False, checkpoint_every=0,
                             use_space=True)
    policy = PunchLearner(cfg).learn(karate_space, StageContext(seed=7, show_progress=False))
    assert policy.config["space"] is not None and not policy.config["space_ignored"]
    assert len(policy.config["space"]["basis"]) == 21
    rollout = PunchExecutor(PunchExecutor.Config(plot=False)).execute(policy, StageContext(show_progress=False))
    assert not rollout.fell and rollout.summary_stats["space_residual_rad"] < 1e-9
    check_artifact_roundtrip(policy, tmp_path / "policy")
    weighted = learn(duration=1.5)
    assert weighted.config["space"] is None
    other = PunchExecutor(PunchExecutor.Config(plot=False)).execute(weighted, StageContext(show_progress=False))
    assert "space_residual_rad" not in other.summary_stats
    assert not np.array_equal(other.joint_target, rollout.joint_target)  # another redundancy resolution


def test_periodic_evaluations_run_the_mean_policy_and_report_when_the_target_is_reached(robot):
    from plugins.punch.learner import evaluate

    cfg = {**SMOKE, "env": EARLY_PUNCH, "episodes": 4, "eval_every": 2, "keep_best": False}
    easy = learn(**cfg, target_ratio=0.5)
    evals = easy.config["evaluations"]
    assert [e["episodes"] for e in evals] == [0, 2, 4]  # the initial mean policy first
    base, _ = evaluate(robot, EARLY_PUNCH, None, record=False)
    assert evals[0]["momentum"] == pytest.approx(base.ball_momentum, abs=1e-12)  # θ = 0: the CoM held still
    # the last evaluation is the final mean policy: the same episode the learner reports
    assert evals[-1]["momentum"] == pytest.approx(easy.config["learned_momentum"], abs=1e-12)
    final, _ = evaluate(robot, EARLY_PUNCH, easy.theta[:100], record=False)
    assert final.ball_momentum == pytest.approx(evals[-1]["momentum"], abs=1e-12)
    assert easy.config["episodes_to_target"] == 0  # the start already beats half the baseline
    hard = learn(**cfg, target_ratio=10.0)
    assert hard.config["episodes_to_target"] is None
    assert [e["momentum"] for e in hard.config["evaluations"]] == [e["momentum"] for e in evals]


def test_stop_at_target_ends_learning_at_the_first_evaluation_at_the_target():
    cfg = {**SMOKE, "env": EARLY_PUNCH, "episodes": 6, "eval_every": 2, "keep_best": False, "target_ratio": 0.5}
    stopped = learn(**cfg, stop_at_target=True)
    full = learn(**cfg)
    assert stopped.config["episodes_run"] == 2 and len(stopped.learning_curve) == 2  # the first evaluation after 0
    assert full.config["episodes_run"] == 6
    assert np.array_equal(stopped.learning_curve, full.learning_curve[:2])  # the same run, cut short
    assert [e["episodes"] for e in stopped.config["evaluations"]] == [0, 2]
    with pytest.raises(ConfigError, match=r"stop_at_target = true: needs eval_every > 0"):
        PunchLearnerConfig(stop_at_target=True, eval_every=0)


def test_the_pgpe_std_rule_is_an_option_and_log_is_the_default():
    from plugins.punch.options import PgpeConfig

    assert PgpeConfig().sigma_update == "log"
    log = learn(env=EARLY_PUNCH, keep_best=False)
    additive = learn(env=EARLY_PUNCH, keep_best=False, pgpe=PgpeConfig(sigma_update="additive"))
    assert log.config["pgpe"]["sigma_update"] == "log" and additive.config["pgpe"]["sigma_update"] == "additive"
    assert np.array_equal(log.learning_curve[:2], additive.learning_curve[:2])  # the first pair: same ε, same m
    assert not np.allclose(log.theta[100:], additive.theta[100:])  # the std steps differ
    with pytest.raises(ConfigError, match=r"sigma_update = \"exp\": must be 'log' or 'additive'"):
        PgpeConfig(sigma_update="exp")  # type: ignore[arg-type]


def test_keep_best_returns_the_best_evaluated_mean_policy():
    cfg = {**SMOKE, "env": EARLY_PUNCH, "episodes": 6, "eval_every": 2}
    kept = learn(**cfg)
    last = learn(**cfg, keep_best=False)
    assert np.array_equal(kept.learning_curve, last.learning_curve)  # the same learning run
    evals = [e["momentum"] for e in kept.config["evaluations"] if not e["lost_contact"]]
    assert last.config["learned_momentum"] == pytest.approx(last.config["last_mean_policy"]["momentum"], abs=1e-12)
    assert kept.config["learned_momentum"] >= max([*evals, kept.config["last_mean_policy"]["momentum"]]) - 1e-12
    if kept.config["kept_evaluation_at_episode"] is not None:
        assert not np.array_equal(kept.theta[:100], last.theta[:100])


def test_the_lip_speed_shaping_bounds_the_acceleration_and_brakes_before_the_range_ends(robot):
    """zmp_shift (the filter option): |Δv| per control step ≤ ω² · zmp_shift · dt, and v² ≤ 2 a_max (range −
    offset)."""
    env = PunchEnv(robot, PunchEnvConfig(com_control="filter", zmp_shift=0.01, duration=0.1))
    env.reset()
    s = env.settings
    a_max = env._omega2 * s.zmp_shift
    assert 9.81 / 0.3 < env._omega2 < 9.81 / 0.15  # ω² = g / CoM height above the soles
    env.speed = 0.0
    assert env._lip_limited(0.2, 0.0) == pytest.approx(a_max * s.control_dt)  # acceleration-bound
    env.speed = 0.1
    near_end = s.com_range - 0.001
    assert env._lip_limited(0.2, near_end) == pytest.approx(max(np.sqrt(2 * a_max * 0.001), 0.1 - a_max *
                                                                s.control_dt))
    env.speed = 0.0
    assert env._lip_limited(-0.2, -s.com_range) == pytest.approx(0.0)  # no room left behind


def test_the_punch_rollout_s_com_and_zmp_agree_with_an_independent_computation(robot):
    """Issue #7: the learned punch executes in MuJoCo; its logged CoM is Pinocchio's of the logged states and,
    before the fist reaches the ball, its contact ZMP is the cart-table ZMP of the logged CoM."""
    from pipeline.testing import rollout_com_zmp_disagreement

    policy = learn(episodes=2, env=EARLY_PUNCH)
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(policy,
                                                                                  StageContext(show_progress=False))
    quiet = (rollout.time > 0.3) & (rollout.time < rollout.summary_stats["hit_time_s"] - 0.05)
    com_err, zmp_p95 = rollout_com_zmp_disagreement(robot, rollout, keep=quiet)
    print(f"\npunch rollout: CoM {com_err:.1e} m, contact vs cart-table ZMP p95 {zmp_p95 * 1000:.2f} mm")
    assert com_err < 1e-9
    assert zmp_p95 < 0.003


def test_recording_an_episode_does_not_change_it(robot, monkeypatch):
    """The record recomputes MuJoCo's derived quantities (which mj_step leaves one step behind) every control
    step; doing that on the live data would change the episode, because the policy's state reads the CoM."""
    env = PunchEnv(robot, PunchEnvConfig(duration=4.2))
    theta = np.random.default_rng(4).normal(0.0, 0.05, 100)

    def episode(record):
        run_episode(env, mean_action(theta), record=record)
        return np.array(env.sim.data.qpos), env.ball_momentum

    plain, recorded = episode(False), episode(True)
    assert np.array_equal(plain[0], recorded[0]) and plain[1] == recorded[1]
    monkeypatch.setattr(PunchEnv, "_sample", lambda self, targets: (self.sim.sync(), self._read_sample(self.record,
                                                                                                      targets)))
    assert not np.array_equal(plain[0], episode(True)[0])  # the check above can fail


def test_after_hit_ends_the_episode_a_fixed_time_after_the_hit_with_the_same_rewards_until_then(robot):
    """after_hit = 0.25 s: the episode stops at the first learning step ≥ 0.25 s after the hit; up to there the
    rewards are those of the full-length episode (the end changes nothing before it)."""
    def rewards(after_hit):
        env = PunchEnv(robot, PunchEnvConfig(duration=4.6, after_hit=after_hit))
        env.reset()
        out = []
        while not env.done:
            out.append(env.step(0.0)[1])
        return env, out

    full_env, full = rewards(0.0)
    short_env, short = rewards(0.25)
    hit = short_env.punch_hit_time
    assert hit == full_env.punch_hit_time is not None and hit >= short_env.settings.motion.start
    assert hit + 0.25 <= short_env.t < hit + 0.25 + short_env.settings.learn_dt
    assert len(short) < len(full) == 92 and short == full[: len(short)]
    with pytest.raises(ConfigError, match="after_hit"):
        PunchEnvConfig(after_hit=-1.0)


def test_the_closed_zmp_loop_also_drives_the_feature_space_controller(robot, karate_space):
    """The closed ZMP loop (the default) with the CoM redundancy resolved in the karate clip's space: a gentle lean
    back and forward keeps ground contact, hits the ball, and the measured ZMP follows the objective ZMP (measured:
    2.4 mm RMS)."""
    env = PunchEnv(robot, PunchEnvConfig(), space_basis(robot, karate_space))
    run_episode(env, lambda x: 0.0 if x[1] < 1.5 else (-0.01 if x[1] < 3.3 else 0.05), record=True)
    assert not (env.jumped or env.fell) and env.hit_time is not None and env.ball_momentum > 0.02
    assert env.record is not None
    assert env.record.zmp_tracking_rms(0.3, env.hit_time) < 0.005
