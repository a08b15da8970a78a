"""Policy-gradient learning: policies, basis functions, critics, actor-critic, PG/NPG/ARM-PG (ch. 2–4, App. A, D).

- :mod:`.policy` — Gaussian and softmax policies with analytic ∇log π.
- :mod:`.basis` — Gaussian grids and the NGnet, with a separable fast evaluation.
- :mod:`.critic` — discrete TD and continuous-time TD critics.
- :mod:`.actor_critic` — actor-critic with eligibility traces (eq. 4.23, eq. 3.11–3.15), driven step by step.
- :mod:`.gradients` — GPOMDP/MCG, Fisher estimate, natural gradient, ARM-PG (Algorithm 1).
- :mod:`.pgpe` — parameter-exploring policy gradients with symmetric sampling (Sehnke et al. 2010).
- :mod:`.mdp` — finite MDPs with exact η, ∇η, Fisher matrix; the 3-state MDP of ch. 2.4.
- :mod:`.arm` — Jacobian-transpose vs natural-gradient IK on a planar 3-link arm (App. D).
"""

from pipeline.learning.actor_critic import ActorCritic, ContinuousActorCritic
from pipeline.learning.arm import IKPath, PlanarArm, ik_step, solve_ik, straight_line_deviation
from pipeline.learning.basis import GaussianGrid, NGnet
from pipeline.learning.critic import ContinuousTDCritic, TDCritic, continuous_td_error
from pipeline.learning.gradients import (
    OnlineGPOMDP,
    arm_direction,
    discounted_trace,
    fisher_estimate,
    gpomdp,
    natural_direction,
    sampled_ascent,
)
from pipeline.learning.mdp import (
    ExactGradients,
    FiniteMDP,
    three_state_features,
    three_state_mdp,
    three_state_problem,
)
from pipeline.learning.pgpe import PGPE
from pipeline.learning.policy import GaussianPolicy, SoftmaxPolicy, StochasticPolicy

__all__ = [
    "PGPE",
    "ActorCritic",
    "ContinuousActorCritic",
    "ContinuousTDCritic",
    "ExactGradients",
    "FiniteMDP",
    "GaussianGrid",
    "GaussianPolicy",
    "IKPath",
    "NGnet",
    "OnlineGPOMDP",
    "PlanarArm",
    "SoftmaxPolicy",
    "StochasticPolicy",
    "TDCritic",
    "arm_direction",
    "continuous_td_error",
    "discounted_trace",
    "fisher_estimate",
    "gpomdp",
    "ik_step",
    "natural_direction",
    "sampled_ascent",
    "solve_ik",
    "straight_line_deviation",
    "three_state_features",
    "three_state_mdp",
    "three_state_problem",
]
