"""``punch`` learner: the CoM policy of the ball punch by PGPE or actor-critic (ch. 4.4–4.5), with checkpoints."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from pipeline.artifacts import FeatureSpace, Policy
from pipeline.config import build_options, option_error, options_table
from pipeline.errors import ConfigError, InputError
from pipeline.stages import Learner, StageContext
from plugins.punch.options import ActorCriticConfig, PgpeConfig, PunchEnvConfig

if TYPE_CHECKING:  # the task, its controller and training pull MuJoCo and Pinocchio: imported where they run
    from pipeline.robot.model import Robot
    from plugins.punch.controller import SpaceBasis
    from plugins.punch.env import PunchEnv
    from plugins.punch.training import LearnState

TASK = "punch"
ALGORITHMS = {"pgpe": "pgpe_symmetric", "actor_critic": "actor_critic_eq4.23"}


MOVED_OPTIONS = {
    "pgpe_sigma": "pgpe.sigma", "pgpe_rate": "pgpe.rate", "pgpe_sigma_rate": "pgpe.sigma_rate",
    "actor_rate": "actor_critic.actor_rate", "critic_rate": "actor_critic.critic_rate",
    "sigma": "actor_critic.sigma", "discount": "actor_critic.discount",
    **{name: f"env.{name}" for name in ("physics_dt", "duration", "after_hit", "max_speed", "speed_filter",
                                        "zmp_shift", "com_range", "com_control")},
    "zmp_feedback": "env.zmp_loop.zmp_feedback", "zmp_range": "env.zmp_loop.zmp_range",
    "zmp_pole_ratio": "env.zmp_loop.pole_ratio",
    **{name: f"env.control.{name}" for name in ("phi", "com_arm_cost", "arm_body_cost", "space_posture_gain")},
    "ball_gap": "env.ball.gap", "punch_bias": "env.motion.bias",
}
"""The flat keys of punch learner 0.2 and where each lives now (a config that uses one is refused, naming it)."""


@dataclass(frozen=True)
class PunchLearnerConfig:
    """The ``[learn]`` table of the punch learner; the task, PGPE and the actor-critic are its sub-tables."""

    episodes: int = 1000
    """Learning episodes (the dissertation converged in about 3000; PGPE runs them in pairs: give an even number)."""
    algorithm: Literal["pgpe", "actor_critic"] = "pgpe"
    """``pgpe``: parameter-exploring policy gradients (one perturbation of θ per episode, in ± pairs; Sehnke et
    al. 2010) on the dissertation's policy and basis; ``actor_critic``: the dissertation's eq. 4.23 (Gaussian
    action noise every 50 ms, TD(0) critic). How the two compare on this task: docs/punch.md."""
    env: PunchEnvConfig = field(default_factory=PunchEnvConfig)
    """The task: episode, CoM control, controller, punch motion and ball."""
    pgpe: PgpeConfig = field(default_factory=PgpeConfig)
    """``algorithm = "pgpe"`` only."""
    actor_critic: ActorCriticConfig = field(default_factory=ActorCriticConfig)
    """``algorithm = "actor_critic"`` only."""
    keep_best: bool = True
    """The learned policy is the mean policy of the best periodic evaluation (largest ball momentum with ground
    contact kept), not necessarily the last one; the policy's config reports both."""
    eval_every: int = 50
    """Run the deterministic (mean) policy every this many episodes and record its ball momentum (0: never);
    the policy's config then reports the first evaluation at ``target_ratio`` × the baseline."""
    target_ratio: float = 2.3
    """The momentum ratio over the baseline that counts as reaching the dissertation's result (×2.3)."""
    stop_at_target: bool = False
    """End learning at the first periodic evaluation at ``target_ratio`` × the baseline with ground contact kept
    (needs ``eval_every`` > 0), before ``episodes``: for studies of the episodes to ×2.3."""
    checkpoint_every: int = 100
    """Save checkpoint.npz every this many episodes (0: never). In a run it is kept in ``05_learn.checkpoint/``
    beside the stage folder, which an interrupted run leaves and ``--resume`` continues from (same config and seed:
    the same policy as an uninterrupted run); when learning ends it is copied into the stage folder."""
    resume: str = ""
    """Path of a checkpoint.npz to continue from (its episodes count towards ``episodes``)."""
    use_space: bool = False
    """Resolve the CoM redundancy in the given FeatureSpace (ch. 5.5; the right arm kept outside it, see
    plugins.punch.controller) instead of the weighted pseudo-inverse. True needs a space; False ignores one."""
    space_dims: int = 0
    """Use the first this many columns of the space (0: all of them, the space's M)."""
    plot: bool = True
    """Write learning_curve.png, policy.png and com_reference.png beside the artifact."""

    moved_options: ClassVar[dict[str, str]] = MOVED_OPTIONS

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise option_error("algorithm", self.algorithm, f"must be one of {', '.join(map(repr, ALGORITHMS))}")
        if not self.episodes >= 1:
            raise option_error("episodes", self.episodes, "must be >= 1")
        if self.algorithm == "pgpe" and (self.episodes < 2 or self.episodes % 2):
            raise option_error("episodes", self.episodes, "pgpe runs episodes in ± pairs; set an even number >= 2")
        for name in ("eval_every", "checkpoint_every", "space_dims"):
            if not getattr(self, name) >= 0:
                raise option_error(name, getattr(self, name), "must be >= 0 (0: off)")
        if not self.target_ratio > 0:
            raise option_error("target_ratio", self.target_ratio, "must be > 0")
        if self.stop_at_target and self.eval_every == 0:
            raise option_error("stop_at_target", self.stop_at_target, "needs eval_every > 0 (the evaluations it "
                               "stops at); set eval_every or stop_at_target = false")


def learner_config(policy: Policy) -> PunchLearnerConfig:
    """The typed learner config a punch policy was learnt with, rebuilt from the nested table in its config by
    the run config's own reader (:func:`pipeline.config.build_options`): a bad or missing value in a policy file
    fails naming its key (``policy: [learn.env.ball] gap = -1.0: must be > 0 m ...``)."""
    names = {f.name for f in dataclasses.fields(PunchLearnerConfig)}
    table = {k: v for k, v in policy.config.items() if k in names}
    flat = sorted(set(policy.config) & set(MOVED_OPTIONS))
    if flat or "env" not in table:
        raise InputError(f"[execute] punch: the policy's config holds the flat options of punch learner 0.2 "
                         f"({', '.join(flat[:3]) or 'no [learn.env] table'}); relearn it with the punch learner "
                         "0.3 (nested options)", key=flat[0] if flat else "env")
    try:
        return build_options(PunchLearnerConfig, table, "learn", PunchLearner.name)
    except ConfigError as exc:
        raise InputError(f"[execute] punch: the policy's learner config is invalid: {exc}; relearn it with the "
                         "punch learner", **exc.evidence) from None


def evaluate(robot: Robot, settings: PunchEnvConfig, actor: np.ndarray | None, record: bool = True,
             space: SpaceBasis | None = None) -> tuple[PunchEnv, float]:
    """One episode of the deterministic policy (mean action; zero speed when ``actor`` is None)."""
    from plugins.punch.env import PunchEnv, run_episode
    from plugins.punch.training import mean_action

    env = PunchEnv(robot, settings, space)
    act = mean_action(actor) if actor is not None else (lambda x: 0.0)
    return env, run_episode(env, act, record=record)


class PunchLearner(Learner):
    """Learn the CoM movement of a strong ball punch on HOAP-2 by PGPE (default) or actor-critic (dissertation 4.5)."""

    name = "punch"
    version = "0.5.0"
    Config = PunchLearnerConfig
    config: PunchLearnerConfig

    @classmethod
    def needs(cls, options: PunchLearnerConfig) -> tuple[str, ...]:
        return ("feature_space",) if options.use_space else ()

    def learn(self, space: FeatureSpace | None, ctx: StageContext) -> Policy:
        from plugins.punch.controller import space_basis
        from plugins.punch.env import PunchEnv
        from plugins.punch.training import GRID_COUNTS, GRID_HIGHS, GRID_LOWS, LearnState, make_grid, train, train_pgpe

        cfg = self.config
        if cfg.use_space and not isinstance(space, FeatureSpace):
            got = "none" if space is None else type(space).__name__
            raise InputError(f"[learn] punch: use_space = true needs a FeatureSpace (from a select stage), got "
                             f"{got}; give one or set use_space = false for the weighted pseudo-inverse of eq. 4.14")
        robot = ctx.robot
        settings = cfg.env
        basis = space_basis(robot, space, cfg.space_dims) if cfg.use_space and space is not None else None
        env = PunchEnv(robot, settings, basis)
        n = make_grid().n_features
        given = LearnState.load(Path(cfg.resume), n) if cfg.resume else None
        resumed_at = len(given.curve) if given is not None else 0
        # in a run the checkpoints outlive an interruption (ctx.checkpoint_path); one there is this config's own
        run_ckpt = ctx.checkpoint_path("checkpoint.npz") if cfg.checkpoint_every else None
        if run_ckpt is not None and run_ckpt.is_file():
            state = _run_checkpoint(run_ckpt, n)
        elif given is not None:
            state = given
        else:
            state = LearnState(np.zeros(n), np.zeros(n), [], [], np.random.default_rng(ctx.seed))
        ckpt = (run_ckpt or ctx.extra_path("checkpoint.npz")) if cfg.checkpoint_every else None

        saved = [len(state.curve) // cfg.checkpoint_every if cfg.checkpoint_every else 0]

        def on_episode(episode: int, st: LearnState) -> None:
            if ckpt is not None and (episode + 1) // cfg.checkpoint_every > saved[0]:
                st.save(ckpt)
                saved[0] = (episode + 1) // cfg.checkpoint_every
            bar.update(episode + 1 - bar.n)

        start = len(state.curve)
        baseline_env, _ = evaluate(robot, settings, None, record=False, space=basis)
        target = cfg.target_ratio * baseline_env.ball_momentum
        stop = target if cfg.stop_at_target else None
        with ctx.counter(cfg.episodes, initial=start, desc=f"punch ({cfg.algorithm})") as bar:
            if cfg.algorithm == "pgpe":
                train_pgpe(env, cfg.pgpe, cfg.episodes, state, on_episode, eval_every=cfg.eval_every,
                           stop_momentum=stop)
            else:
                train(env, cfg.actor_critic, cfg.episodes, state, on_episode, eval_every=cfg.eval_every,
                      stop_momentum=stop)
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
            **options_table(cfg),  # the learner's resolved [learn] table, sub-tables nested (learner_config)
            "theta_layout": {"actor": [0, n], "critic" if cfg.algorithm == "actor_critic" else "std": [n, 2 * n]},
            "grid": {"lows": list(GRID_LOWS), "highs": list(GRID_HIGHS), "counts": list(GRID_COUNTS)},
            "resumed_at_episode": resumed_at,  # of the `resume` checkpoint: a run continued after an interruption
            # learns what it would have learnt uninterrupted, and says so in its meta.json, not here
            "space_ignored": space is not None and basis is None,
            "space": None if basis is None else basis.as_dict(),
            "baseline_momentum": baseline_env.ball_momentum,
            "learned_momentum": final_env.ball_momentum,
            "learned_return": final_return,
            "momentum_per_episode": state.momentum,
            "evaluations": [{"episodes": e, "momentum": m, "lost_contact": lost} for e, m, lost in state.evaluations],
            "episodes_to_target": reached[0] if reached else None,
            "episodes_run": len(state.curve),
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


def _run_checkpoint(path: Path, n_features: int) -> LearnState:
    """The learn state of the run's own checkpoint, or an InputError saying how to get past a damaged one."""
    from plugins.punch.training import LearnState

    try:
        return LearnState.load(path, n_features)
    except InputError as exc:
        raise InputError(f"{exc.message.split(';')[0]}; move the folder {path.parent} away to learn from the start, "
                         "or rerun with --force (it is then kept aside)", path=str(path)) from None
