"""Punch learning on the Unitree G1 (issue #25): per seed, the baseline (CoM held still) and the learned momentum.

The punch learner with its default options (PGPE) on G1 from its robot.toml alone, for ``seeds`` seeds (0 ..
seeds − 1) of ``episodes`` episodes each, one after the other in this process; no target (the dissertation's
figures are HOAP-2's with a 0.1 kg ball; G1's ball is scaled with its arm, 0.41 kg). Each row: the baseline and
the deterministic learned policy's ball momentum [kg·m/s], their ratio, whether the learned punch kept both soles
down, and the wall time; the last row the seeds' mean and spread.

Run ``python -m benchmarks.punch_g1 [seeds] [episodes] [workers]`` (default 5 seeds × 300 episodes in one process;
about 1.5 s an episode on one core of the development machine, so the default takes about 40 min; 2 seeds × 20
episodes about 1 min).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys
import time
from typing import Any

import numpy as np

from pipeline.stages import StageContext
from plugins.punch.learner import PunchLearner, PunchLearnerConfig


def learn_seed(seed: int, episodes: int) -> dict[str, Any]:
    """One learning run on G1: baseline and learned momentum (the learner's own evaluation of both)."""
    ctx = StageContext(robot_name="g1", seed=seed, show_progress=False)
    start = time.perf_counter()
    policy = PunchLearner(PunchLearnerConfig(episodes=episodes, plot=False, checkpoint_every=0)).learn(None, ctx)
    wall = time.perf_counter() - start
    base, learned = policy.config["baseline_momentum"], policy.config["learned_momentum"]
    return {"benchmark": "punch_learning_g1", "robot": "g1", "seed": seed, "episodes": episodes,
            "baseline_momentum_kg_m_s": base, "learned_momentum_kg_m_s": learned,
            "ratio": learned / base if base else float("nan"),
            "learned_lost_contact": bool(policy.config["final_lost_contact"]),
            "wall_s": wall, "wall_per_episode_s": wall / episodes}


def run(seeds: int = 5, episodes: int = 300, workers: int = 1) -> list[dict[str, Any]]:
    """The per-seed rows and a summary row (module docstring); ``workers`` > 1 learns that many seeds at once, each
    in its own process (the rows are the same, in seed order)."""
    rows = []
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            done = pool.map(learn_seed, range(seeds), [episodes] * seeds)
    else:
        done = map(learn_seed, range(seeds), [episodes] * seeds)
    for seed, row in enumerate(done):
        rows.append(row)
        print(f"seed {seed}: baseline {rows[-1]['baseline_momentum_kg_m_s']:.4f} -> learned "
              f"{rows[-1]['learned_momentum_kg_m_s']:.4f} kg·m/s (x{rows[-1]['ratio']:.2f})", file=sys.stderr,
              flush=True)
    learned = np.array([r["learned_momentum_kg_m_s"] for r in rows])
    ratios = np.array([r["ratio"] for r in rows])
    rows.append({"benchmark": "punch_learning_g1_summary", "seeds": seeds, "episodes": episodes,
                 "baseline_momentum_kg_m_s": rows[0]["baseline_momentum_kg_m_s"],
                 "learned_momentum_mean_kg_m_s": float(learned.mean()),
                 "learned_momentum_std_kg_m_s": float(learned.std()), "ratio_mean": float(ratios.mean()),
                 "ratio_min": float(ratios.min()), "any_lost_contact": any(r["learned_lost_contact"] for r in rows)})
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    n_seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    n_episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 300
    for r in run(n_seeds, n_episodes, int(sys.argv[3]) if len(sys.argv) > 3 else 1):
        print(results_line(r), flush=True)
