"""``punch``: learning the CoM movement of a ball punch on HOAP-2 (dissertation ch. 4.5).

* :class:`PunchLearner` (stage ``learn``): a policy gradient on the CoM speed along a line at φ = π/3 with
  the dissertation's 10 × 10 Gaussian-grid policy, reward ``(t − 2.5)|v_ball|`` and −5 for leaving the ground
  (eq. 4.26). ``algorithm = "pgpe"`` (default; parameter-exploring PG, one ± perturbation of the weights per
  pair of episodes) or ``"actor_critic"`` (eq. 4.23: Gaussian action noise, TD(0) critic, eligibility trace).
  ``Policy.theta`` = [mean-policy weights (100), PGPE std or critic weights (100)] (``config["theta_layout"]``).
  With ``use_space = true`` and a FeatureSpace, the CoM redundancy is resolved in the demonstration's feature
  space (ch. 5.5; the right arm kept outside it) instead of the weighted pseudo-inverse; the restricted basis is
  stored in ``config["space"]`` so the executor replays the same controller.
* :class:`PunchExecutor` (stage ``execute``): runs a learned policy's mean action once in MuJoCo.

The task lives in :mod:`plugins.punch.env`, its controller in :mod:`plugins.punch.controller`, the options of
both in :mod:`plugins.punch.options`. Importing the package (what listing the plugins does) imports the options,
not the task: the learner and the executor import the MuJoCo / Pinocchio modules inside their methods.
"""

from __future__ import annotations

from pipeline import hookimpl
from pipeline.stages import Executor, Learner
from plugins.punch.executor import PunchExecutor, PunchExecutorConfig
from plugins.punch.learner import PunchLearner, PunchLearnerConfig
from plugins.punch.options import PunchEnvConfig

__all__ = ["PunchEnvConfig", "PunchExecutor", "PunchExecutorConfig", "PunchLearner", "PunchLearnerConfig"]


@hookimpl
def synergy_learners() -> list[type[Learner]]:
    return [PunchLearner]


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [PunchExecutor]
