"""How strong a punch can the learner's policy class give? Searches that optimise the momentum itself.

The learners maximise the return of eq. 4.26; the acceptance measures the ball momentum of the mean policy. This
script searches the same policy (the 10 × 10 Gaussian grid over (CoM x, t), μ = θᵀφ) for the largest momentum
with ground contact kept (score 0 when contact is lost):

- ``cem``: the cross-entropy method (population ``pop``, the best ``elite`` refit a diagonal Gaussian);
- ``pgpe``: the punch learner's PGPE with its default hyper-parameters, scored by the momentum instead of the
  return (``pop`` episodes per iteration, in ± pairs) — the learner with the reported figure as its objective.

A diagnostic, not a learner of the task as printed: it optimises the reported figure directly.

    python -m benchmarks.punch_ceiling [iterations] [pop] [seed] [method=cem|pgpe] [key=value ...]

``key=value`` sets a punch learner option by its dotted name (``env.ball.gap=0.02``, ``pgpe.sigma=0.01``).

Prints one JSON row per iteration (best so far, ratio to the baseline) and a summary.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from benchmarks._cli import split_fields
from pipeline.config import build_options, nest_dotted
from pipeline.learning import PGPE
from pipeline.robot import load_robot
from pipeline.versions import results_line
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.learner import PunchLearnerConfig
from plugins.punch.training import make_grid, mean_action


def search(iterations: int = 30, pop: int = 20, seed: int = 0, elite: int = 5, std0: float = 0.05,
           method: str = "cem", **settings: Any) -> list[dict[str, Any]]:
    robot = load_robot("hoap2")
    cfg = build_options(PunchLearnerConfig, nest_dotted(settings), "learn", "punch")  # dotted keys: env.ball.gap
    env = PunchEnv(robot, cfg.env)
    grid = make_grid()
    rng = np.random.default_rng(seed)
    run_episode(env, lambda x: 0.0)
    baseline = env.ball_momentum
    mean, std = np.zeros(grid.n_features), np.full(grid.n_features, std0)
    best, best_theta, rows = 0.0, mean.copy(), []
    pgpe = PGPE(grid.n_features, cfg.pgpe.sigma, cfg.pgpe.rate, cfg.pgpe.sigma_rate)
    history: list[float] = []

    def score(theta: np.ndarray) -> float:
        run_episode(env, mean_action(theta, grid))
        return 0.0 if (env.jumped or env.fell) else env.ball_momentum

    start = time.perf_counter()
    for it in range(iterations):
        if method == "pgpe":
            thetas, scores = np.empty((pop, grid.n_features)), np.empty(pop)
            for k in range(0, pop - 1, 2):
                eps = pgpe.sample(rng)
                thetas[k], thetas[k + 1] = pgpe.mean + eps, pgpe.mean - eps
                scores[k], scores[k + 1] = score(thetas[k]), score(thetas[k + 1])
                history += [scores[k], scores[k + 1]]
                pgpe.update(eps, scores[k], scores[k + 1], history)
            mean = pgpe.mean.copy()
        else:
            thetas = mean + std * rng.standard_normal((pop, grid.n_features))
            scores = np.array([score(theta) for theta in thetas])
        order = np.argsort(scores)[::-1][:elite]
        if scores[order[0]] > best:
            best, best_theta = float(scores[order[0]]), thetas[order[0]].copy()
        if method != "pgpe":
            mean = thetas[order].mean(axis=0)
            std = np.maximum(thetas[order].std(axis=0), 0.002)
        run_episode(env, mean_action(mean, grid))
        mean_m = 0.0 if (env.jumped or env.fell) else env.ball_momentum
        rows.append({"benchmark": "punch_ceiling_iteration", "iteration": it + 1, "episodes": (it + 1) * (pop + 1),
                     "best_momentum_kg_m_s": best, "best_ratio": best / baseline,
                     "mean_policy_ratio": mean_m / baseline,
                     "elite_ratio_mean": float(scores[order].mean() / baseline)})
        print(results_line(rows[-1]), flush=True)
    rows.append({"benchmark": "punch_ceiling", "method": method, "settings": settings, "iterations": iterations,
                 "pop": pop,
                 "seed": seed, "baseline_momentum_kg_m_s": baseline, "best_momentum_kg_m_s": best,
                 "best_ratio": best / baseline, "wall_s": time.perf_counter() - start,
                 "best_theta": best_theta.round(5).tolist()})
    return rows


if __name__ == "__main__":
    pos, kw = split_fields(sys.argv[1:], strings=("method", "env.com_control"))
    counts = [int(p) for p in pos[:3]] + [30, 20, 0][len(pos[:3]):]
    out = search(counts[0], counts[1], counts[2], **kw)
    print(results_line(out[-1]))
