"""``punch`` learner: the CoM policy of the ball punch by actor-critic (ch. 4.4–4.5), with checkpoints."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pipeline.artifacts import FeatureSpace, Policy
from pipeline.errors import ConfigError, InputError
from pipeline.robot.model import Robot
from pipeline.stages import Learner, StageContext
from plugins.punch.com_loop import ZmpLoopSettings
from plugins.punch.controller import ControlSettings, PunchSettings, SpaceBasis, space_basis
from plugins.punch.env import EnvSettings, PunchEnv, run_episode
from plugins.punch.learning import (
    GRID_COUNTS,
    GRID_HIGHS,
    GRID_LOWS,
    Hyper,
    LearnState,
    PgpeHyper,
    make_grid,
    mean_action,
    train,
    train_pgpe,
)
from plugins.punch.scene import BallSpec

TASK = "punch"
ALGORITHMS = {"pgpe": "pgpe_symmetric", "actor_critic": "actor_critic_eq4.23"}


@dataclass(frozen=True)
class PunchLearnerConfig:
    episodes: int = 1000
    """Learning episodes (the dissertation converged in about 3000; PGPE runs them in pairs: give an even number)."""
    algorithm: Literal["pgpe", "actor_critic"] = "pgpe"
    """``pgpe``: parameter-exploring policy gradients (one perturbation of θ per episode, in ± pairs; Sehnke et
    al. 2010) on the dissertation's policy and basis; ``actor_critic``: the dissertation's eq. 4.23 (Gaussian
    action noise every 50 ms, TD(0) critic). Measured on this task: PGPE's 5-seed mean reaches the
    dissertation's ×2.3 after 1400 episodes (docs/punch.md); the actor-critic reached ×1.41 in 300 (ball at 1 cm)."""
    pgpe_sigma: float = 0.05
    """[m/s] PGPE: initial std of the perturbation of each policy weight."""
    pgpe_rate: float = 0.1
    """PGPE: step size of the mean (the return difference is scaled by the returns' recent std)."""
    pgpe_sigma_rate: float = 0.05
    """PGPE: step size of the perturbation std (0 keeps it fixed)."""
    actor_rate: float = 3e-6
    """actor_critic: α of θ ← θ + α D_t δ_t."""
    critic_rate: float = 0.05
    """actor_critic: step size of the critic's TD(0) update."""
    sigma: float = 0.01
    """[m/s] actor_critic: σ of the Gaussian policy (fixed). Larger σ moves the CoM a centimetre by chance before
    the punch (std ≈ σ·√(t·learn_dt)), enough to push the ball early or to miss it."""
    discount: float = 0.95
    """actor_critic: β, the discount of the TD error and the decay of the eligibility trace D."""
    physics_dt: float = 0.0005
    """[s] MuJoCo step (dissertation 0.2 ms; see benchmarks/punch.py for the 0.2/0.5/1 ms comparison)."""
    duration: float = 4.2
    """[s] episode length."""
    after_hit: float = 0.0
    """[s] when > 0, end the episode this long after the hit (at most at ``duration``): the return then ranks punches
    by strength, not by how early they land (see plugins.punch.env.EnvSettings.after_hit)."""
    max_speed: float = 0.2
    """[m/s] CoM speed limit along the line."""
    speed_filter: float = 0.15
    """[s] low-pass time constant of the commanded CoM speed."""
    zmp_shift: float = 0.0
    """[m] when > 0, shape the CoM speed by the linear inverted pendulum instead of ``speed_filter``: the
    cart-table ZMP kept within this distance of the CoM (see plugins.punch.env.EnvSettings.zmp_shift)."""
    com_range: float = 0.03
    """[m] CoM reference limit along the line, and the normalisation of the CoM x state."""
    com_control: Literal["filter", "zmp"] = "filter"
    """``filter``: the policy's speed reaches the whole-body controller through ``speed_filter``; ``zmp``: through
    the closed ZMP loop of ch. 4.3 (inverted-pendulum PID and ZMP compensation on the measured ZMP; see
    plugins.punch.com_loop). With ``zmp`` set ``pgpe_sigma`` to about 0.01: at 0.05 and 0.02 most exploratory
    episodes saturate the objective ZMP and lose ground contact, and nothing is learnt (docs/punch.md)."""
    zmp_feedback: float = 1.0
    """``zmp`` only: weight of the measured ZMP error in the compensation (eq. 4.3; 1 as printed, 0 model only)."""
    zmp_range: float = 0.035
    """``zmp`` only: [m] the objective ZMP's limit along the line from the start CoM."""
    zmp_pole_ratio: float = 2.0
    """``zmp`` only: the PID's free closed-loop poles at −this·ω."""
    phi: float = float(np.pi / 3)
    """[rad] CoM line angle from the y axis towards x."""
    ball_gap: float = BallSpec.gap
    """[m] free distance along x from the fist's most forward point at the start pose to the ball (not printed;
    the default gives the dissertation's baseline momentum, see plugins.punch.scene.BallSpec.gap)."""
    punch_bias: float = 0.12
    """[m] q of the punch (hand x from the pelvis); see PunchSettings.bias for why not 0.21."""
    com_arm_cost: float = 100.0
    """Cost of the right-arm joints in the CoM controller (dissertation's 0.01 read as usage: 1/0.01)."""
    arm_body_cost: float = 3.0
    """Cost of the other joints in the punch controller (dissertation 3.0)."""
    keep_best: bool = True
    """The learned policy is the mean policy of the best periodic evaluation (largest ball momentum with ground
    contact kept), not necessarily the last one; the policy's config reports both."""
    eval_every: int = 50
    """Run the deterministic (mean) policy every this many episodes and record its ball momentum (0: never);
    the policy's config then reports the first evaluation at ``target_ratio`` × the baseline."""
    target_ratio: float = 2.3
    """The momentum ratio over the baseline that counts as reaching the dissertation's result (×2.3)."""
    checkpoint_every: int = 100
    """Save checkpoint.npz every this many episodes (0: never)."""
    resume: str = ""
    """Path of a checkpoint.npz to continue from (its episodes count towards ``episodes``)."""
    use_space: bool = False
    """Resolve the CoM redundancy in the given FeatureSpace (ch. 5.5; the right arm kept outside it, see
    plugins.punch.controller) instead of the weighted pseudo-inverse. True needs a space; False ignores one."""
    space_dims: int = 0
    """Use the first this many columns of the space (0: all of them, the space's M)."""
    space_posture_gain: float = 0.0
    """[1/s] null-space pull towards the demonstration's mean posture in the feature space (0: none)."""
    plot: bool = True
    """Write learning_curve.png, policy.png and com_reference.png beside the artifact."""


def env_settings(cfg: PunchLearnerConfig) -> EnvSettings:
    return EnvSettings(physics_dt=cfg.physics_dt, duration=cfg.duration, after_hit=cfg.after_hit,
                       max_speed=cfg.max_speed,
                       speed_filter=cfg.speed_filter, zmp_shift=cfg.zmp_shift, com_range=cfg.com_range,
                       com_control=cfg.com_control,
                       zmp_loop=ZmpLoopSettings(pole_ratio=cfg.zmp_pole_ratio, zmp_range=cfg.zmp_range,
                                                zmp_feedback=cfg.zmp_feedback),
                       control=ControlSettings(phi=cfg.phi, com_arm_cost=cfg.com_arm_cost,
                                               arm_body_cost=cfg.arm_body_cost,
                                               space_posture_gain=cfg.space_posture_gain),
                       punch=PunchSettings(bias=cfg.punch_bias), ball=BallSpec(gap=cfg.ball_gap))


def evaluate(robot: Robot, settings: EnvSettings, actor: np.ndarray | None, record: bool = True,
             space: SpaceBasis | None = None) -> tuple[PunchEnv, float]:
    """One episode of the deterministic policy (mean action; zero speed when ``actor`` is None)."""
    env = PunchEnv(robot, settings, space)
    act = mean_action(actor) if actor is not None else (lambda x: 0.0)
    return env, run_episode(env, act, record=record)


class PunchLearner(Learner):
    """Learn the CoM movement of a strong ball punch on HOAP-2 by actor-critic (dissertation 4.5)."""

    name = "punch"
    version = "0.2.0"
    Config = PunchLearnerConfig
    config: PunchLearnerConfig

    @classmethod
    def needs(cls, options: PunchLearnerConfig) -> tuple[str, ...]:
        return ("feature_space",) if options.use_space else ()

    def learn(self, space: FeatureSpace | None, ctx: StageContext) -> Policy:
        cfg = self.config
        if cfg.use_space and not isinstance(space, FeatureSpace):
            got = "none" if space is None else type(space).__name__
            raise InputError(f"[learn] punch: use_space = true needs a FeatureSpace (from a select stage), got "
                             f"{got}; give one or set use_space = false for the weighted pseudo-inverse of eq. 4.14")
        if cfg.episodes < 1 or cfg.checkpoint_every < 0 or cfg.eval_every < 0:
            raise ConfigError(f"[learn] punch: episodes must be >= 1, checkpoint_every and eval_every >= 0, got "
                              f"{cfg.episodes}, {cfg.checkpoint_every}, {cfg.eval_every}")
        if cfg.algorithm not in ALGORITHMS:
            raise ConfigError(f"[learn] punch: algorithm must be one of {', '.join(ALGORITHMS)}, got "
                              f"{cfg.algorithm!r}", key="algorithm")
        if cfg.algorithm == "pgpe" and cfg.episodes % 2:
            raise ConfigError(f"[learn] punch: pgpe runs episodes in ± pairs; set episodes to an even number "
                              f"(got {cfg.episodes})", key="episodes")
        robot = ctx.robot
        settings = env_settings(cfg)
        basis = space_basis(robot, space, cfg.space_dims) if cfg.use_space and space is not None else None
        env = PunchEnv(robot, settings, basis)
        n = make_grid().n_features
        if cfg.resume:
            state = LearnState.load(Path(cfg.resume), n)
        else:
            state = LearnState(np.zeros(n), np.zeros(n), [], [], np.random.default_rng(ctx.seed))
        ckpt = ctx.extra_path("checkpoint.npz") if cfg.checkpoint_every else None

        saved = [len(state.curve) // cfg.checkpoint_every if cfg.checkpoint_every else 0]

        def on_episode(episode: int, st: LearnState) -> None:
            if ckpt is not None and (episode + 1) // cfg.checkpoint_every > saved[0]:
                st.save(ckpt)
                saved[0] = (episode + 1) // cfg.checkpoint_every
            bar.update(episode + 1 - bar.n)

        start = len(state.curve)
        with ctx.counter(cfg.episodes, initial=start, desc=f"punch ({cfg.algorithm})") as bar:
            if cfg.algorithm == "pgpe":
                train_pgpe(env, PgpeHyper(cfg.pgpe_sigma, cfg.pgpe_rate, cfg.pgpe_sigma_rate), cfg.episodes, state,
                           on_episode, eval_every=cfg.eval_every)
            else:
                train(env, Hyper(cfg.actor_rate, cfg.critic_rate, cfg.sigma, cfg.discount), cfg.episodes, state,
                      on_episode, eval_every=cfg.eval_every)
        baseline_env, _ = evaluate(robot, settings, None, record=False, space=basis)
        target = cfg.target_ratio * baseline_env.ball_momentum
        reached = [e for e, m, lost in state.evaluations if m >= target and not lost]
        actor = state.theta
        final_env, final_return = evaluate(robot, settings, actor, record=True, space=basis)
        last_mean = {"momentum": final_env.ball_momentum, "lost_contact": final_env.jumped or final_env.fell}
        best = max(((m, e) for e, m, lost in state.evaluations if not lost), default=None)
        kept = None
        if cfg.keep_best and state.best_theta is not None and best is not None and \
                (best[0] > final_env.ball_momentum or final_env.jumped or final_env.fell):
            actor, kept = state.best_theta, best[1]
            final_env, final_return = evaluate(robot, settings, actor, record=True, space=basis)
        if cfg.plot:
            self._plot(ctx, state, actor, final_env, baseline_env.ball_momentum, cfg.target_ratio)
        policy_config: dict[str, Any] = {
            **dataclasses.asdict(cfg),
            "env": settings.as_dict(),
            "theta_layout": {"actor": [0, n], "critic" if cfg.algorithm == "actor_critic" else "std": [n, 2 * n]},
            "grid": {"lows": list(GRID_LOWS), "highs": list(GRID_HIGHS), "counts": list(GRID_COUNTS)},
            "resumed_at_episode": start,
            "space_ignored": space is not None and basis is None,
            "space": None if basis is None else basis.as_dict(),
            "baseline_momentum": baseline_env.ball_momentum,
            "learned_momentum": final_env.ball_momentum,
            "learned_return": final_return,
            "momentum_per_episode": state.momentum,
            "evaluations": [{"episodes": e, "momentum": m, "lost_contact": lost} for e, m, lost in state.evaluations],
            "episodes_to_target": reached[0] if reached else None,
            "final_lost_contact": final_env.jumped or final_env.fell,
            "kept_evaluation_at_episode": kept,
            "last_mean_policy": last_mean,
        }
        return Policy(task=TASK, algorithm=ALGORITHMS[cfg.algorithm], robot=robot.name,
                      theta=np.concatenate([actor, state.weights]),
                      learning_curve=np.array(state.curve), seed=ctx.seed, config=policy_config)

    @staticmethod
    def _plot(ctx: StageContext, state: LearnState, actor: np.ndarray, final_env: PunchEnv, baseline: float,
              target_ratio: float) -> None:
        from plugins.punch.plots import plot_com_reference, plot_learning_curve, plot_policy

        if (p := ctx.extra_path("learning_curve.png")) is not None:
            plot_learning_curve(np.array(state.curve), np.array(state.momentum), p, evaluations=state.evaluations,
                                baseline=baseline, target_ratio=target_ratio)
        if (p := ctx.extra_path("policy.png")) is not None:
            plot_policy(actor, p)
        if (p := ctx.extra_path("com_reference.png")) is not None and final_env.record is not None:
            plot_com_reference(final_env.record, p)
