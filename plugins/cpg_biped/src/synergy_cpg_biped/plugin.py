"""The ``cpg_biped`` Learner plugin (entry point ``synergy: cpg_biped = synergy_cpg_biped.plugin``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy
from pipeline.option_checks import check_ranges
from pipeline.stages import Learner, StageContext

if TYPE_CHECKING:  # MuJoCo and Numba are imported when learning starts, not when the plugins are listed
    from synergy_cpg_biped.bo import BOLearner
    from synergy_cpg_biped.es import ESLearner
    from synergy_cpg_biped.learning import CPGLearner
    from synergy_cpg_biped.pgpe import PGPELearner


@dataclass(frozen=True)
class CPGBipedConfig:
    """The ``[learn]`` table of ``plugin = "cpg_biped"``: the learner, its trials and the NGnet learners' rates."""

    trials: int = 1000
    """Number of learning trials (the dissertation plots 1000)."""
    algorithm: Literal["pgpe", "cmaes", "bo", "actor_critic", "value_function"] = "cmaes"
    """cmaes (default): CMA-ES over the 10-parameter mirror-symmetric linear feedback with mirrored pairs, the mean
    and any walking sample exploited once they walk, a stalled search restarted (:mod:`synergy_cpg_biped.es`);
    bo: Bayesian optimisation of the compact feedback, exploiting a θ once it walks (:mod:`synergy_cpg_biped.bo`);
    pgpe: symmetric-sampling PGPE over the same feedback (:mod:`synergy_cpg_biped.pgpe`); actor_critic: the
    dissertation's NGnet policy gradient of ch. 3.3 (the reproduction); value_function: Doya (2000) baseline of
    Fig. 3.5. beta_mu and basis_width apply to the two NGnet learners only. The README compares them on the same
    seeds and says why CMA-ES is the default."""
    trial_seconds: float = 10.0
    """[s] length of a trial without a fall (not given in the dissertation)."""
    learn_dt: float = 0.02
    """[s] learning step: the policy output is held this long, and the TD and trace updates run once per step (not
    given in the dissertation; the README says how the default was chosen)."""
    v_max: float = 1.0
    """Feedback ceiling of eq. 3.4 (not given in the dissertation)."""
    beta_mu: float = 20.0
    """β^μ of eq. 3.15, the learning rate of the policy mean (ch. 3.5.2 prints 20); for the value-function baseline
    its actor rate η. Ignored by cmaes, bo and pgpe. Success rates and trials to success per value: README."""
    basis_width: float = 1.0
    """Width of the NGnet's Gaussians in grid spacings (the basis size of eq. 3.20 is not printed): a smaller width
    makes each basis function more local. Ignored by cmaes, bo and pgpe. Widths compared: README."""
    stop_at_success: bool = False
    """Stop once 10 successive trials end without a fall."""
    success_distance: float = 0.0
    """[m] when > 0, a trial counts towards the 10 only if the body also travelled this far (the printed
    criterion, 0, also accepts standing still)."""
    plot: bool = True
    """Write learning_curve.png beside the artifact."""

    def __post_init__(self) -> None:
        check_ranges(self, at_least_one=("trials",), positive=("trial_seconds", "learn_dt", "basis_width"),
                     nonnegative=("beta_mu", "success_distance"))


class CPGBipedLearner(Learner):
    """Learn sensory feedback to a CPG for 5-link biped walking (CMA-ES by default; the dissertation's actor-critic,
    ch. 3, as ``algorithm = "actor_critic"``)."""

    name = "cpg_biped"
    version = "0.1.0"
    Config = CPGBipedConfig
    config: CPGBipedConfig

    def learn(self, space: FeatureSpace | None, ctx: StageContext) -> Policy:
        from synergy_cpg_biped.bo import BOLearner
        from synergy_cpg_biped.cpg import CPGParams
        from synergy_cpg_biped.es import ESLearner
        from synergy_cpg_biped.feedback import FeedbackWalker
        from synergy_cpg_biped.learning import SUCCESS_RUN, WALK_DISTANCE, CPGLearner, LearningConfig, trials_to_streak
        from synergy_cpg_biped.pgpe import PGPELearner
        from synergy_cpg_biped.walker import Walker, WalkerParams

        cfg = self.config
        wparams = WalkerParams(learn_dt=cfg.learn_dt, trial_seconds=cfg.trial_seconds, cpg=CPGParams(v_max=cfg.v_max))
        learner: CPGLearner | PGPELearner | BOLearner | ESLearner
        if cfg.algorithm == "cmaes":
            learner = ESLearner(FeedbackWalker(wparams), seed=ctx.seed, success_distance=cfg.success_distance)
        elif cfg.algorithm == "bo":
            learner = BOLearner(FeedbackWalker(wparams), seed=ctx.seed, success_distance=cfg.success_distance)
        elif cfg.algorithm == "pgpe":
            learner = PGPELearner(FeedbackWalker(wparams), seed=ctx.seed, success_distance=cfg.success_distance)
        else:
            params = LearningConfig(beta_mu=cfg.beta_mu, basis_width=cfg.basis_width)
            learner = CPGLearner(Walker(wparams), cfg.algorithm, params=params, seed=ctx.seed,
                                 success_distance=cfg.success_distance)
        trials = ctx.progress(range(cfg.trials), total=cfg.trials, desc="cpg_biped trials")
        result = learner.run_iter(trials, stop_at_success=cfg.stop_at_success)
        curve = np.asarray(result.returns, dtype=float)
        path = ctx.extra_path("learning_curve.png") if cfg.plot else None
        if path is not None:
            plot_curve(curve, np.asarray(result.falls), path)
        tts = result.trials_to_success
        # the success criterion (10 trials in a row without a fall) also accepts standing still: say how far the
        # robot went in those 10 trials
        streak_m = float(np.mean(result.distances[tts - SUCCESS_RUN:tts])) if tts is not None else None
        summary = {**dataclasses.asdict(cfg), "trials_run": len(curve), "falls": int(np.sum(result.falls)),
                   "trials_to_success": -1 if tts is None else tts,
                   "success_streak_mean_distance_m": streak_m,
                   "trials_to_printed_success": _or_minus1(trials_to_streak(result.falls, result.distances)),
                   "walk_distance_m": WALK_DISTANCE,
                   "trials_to_walking": _or_minus1(trials_to_streak(result.falls, result.distances, WALK_DISTANCE))}
        return Policy(task="cpg_biped_walk", algorithm=cfg.algorithm, robot="cpg_biped5", theta=result.theta,
                      learning_curve=curve, seed=ctx.seed, config=summary)


def _or_minus1(n: int | None) -> int:
    return -1 if n is None else n


def plot_curve(curve: np.ndarray, falls: np.ndarray, path: object) -> None:
    """Accumulated reward per trial (like Fig. 3.5) with its 10-trial moving average; falls marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.plots import legend, save_figure

    fig, ax = plt.subplots(figsize=(6, 3.5))
    trials = np.arange(1, curve.size + 1)
    ax.plot(trials, curve, lw=0.6, alpha=0.5, label="per trial")
    if curve.size >= 10:
        ax.plot(trials[9:], np.convolve(curve, np.ones(10) / 10, mode="valid"), lw=1.5, label="10-trial mean")
    ax.scatter(trials[falls], curve[falls], s=4, c="r", label="fell")
    ax.set_xlabel("trial")
    ax.set_ylabel("accumulated reward")
    legend(ax, fontsize=7)  # no "fell" entry when no trial fell
    fig.tight_layout()
    save_figure(fig, Path(str(path)), dpi=120)


@hookimpl
def synergy_learners() -> list[type[Learner]]:
    """The plugin's one learner, ``cpg_biped``."""
    return [CPGBipedLearner]
