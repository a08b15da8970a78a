"""Where a PGPE run's trials go: the first trial up and walking, when the noise-free mean μ stands and walks from
every start, and how often the sampled trials still fall once μ walks (the cost of the exploration noise).

``python plugins/cpg_biped/benchmarks/where_trials_go.py SEED ...`` runs PGPE (defaults, ≤ 1000 trials, on to the
walking criterion) and every 20 trials evaluates μ from v0 = 0.05, 0.0875, 0.125, 0.1625, 0.2 m/s (outside the
learner: these evaluations are not trials and change nothing). One JSON line per seed. ``--screen N``: instead, N
random θ ~ N(0, 0.7²) (seed 1), each run from the five starts (stopping at a fall from the first): how many stay up
and walk from all five — what a random search (or BO's initial design) finds.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from synergy_cpg_biped.feedback import FeedbackWalker
from synergy_cpg_biped.learning import WALK_DISTANCE, trials_to_streak
from synergy_cpg_biped.pgpe import PGPELearner, _rollout

from pipeline.versions import results_line

V0S = (0.05, 0.0875, 0.125, 0.1625, 0.2)
EVERY = 20


def trace(seed: int, trials: int = 1000) -> dict[str, object]:
    learner = PGPELearner(FeedbackWalker(), seed=seed, success_distance=WALK_DISTANCE)
    probe = FeedbackWalker()
    falls: list[bool] = []
    dists: list[float] = []
    evals: list[tuple[int, int, int]] = []  # (trials so far, starts without a fall, starts walked ≥ 1 m)
    for t in range(trials):
        if t % EVERY == 0:
            probe.set_feedback(learner.mu)
            runs = [_rollout(probe, v) for v in V0S]
            evals.append((t, sum(not r[1] for r in runs), sum(not r[1] and r[2] >= WALK_DISTANCE for r in runs)))
        _, fell, dist, _ = learner.trial()
        falls.append(bool(fell))
        dists.append(dist)
        if trials_to_streak(falls, dists, WALK_DISTANCE):
            break
    up = next((t for t, u, _ in evals if u == len(V0S)), None)
    walks = next((t for t, _, w in evals if w == len(V0S)), None)
    after = falls[walks:] if walks is not None else []
    return {"benchmark": "cpg_biped_where_trials_go", "algorithm": "pgpe", "seed": seed,
            "printed": trials_to_streak(falls, dists), "walking": trials_to_streak(falls, dists, WALK_DISTANCE),
            "first_trial_up": next((i + 1 for i, f in enumerate(falls) if not f), None),
            "first_trial_walking": next((i + 1 for i, (f, d) in enumerate(zip(falls, dists, strict=True))
                                         if not f and d >= WALK_DISTANCE), None),
            "mean_up_from_all_starts_at": up, "mean_walks_from_all_starts_at": walks,
            "trials_after_mean_walks": len(after), "fall_share_after_mean_walks":
                round(float(np.mean(after)), 3) if after else None, "mean_evaluations": evals}


def screen(n: int, scale: float = 0.7, seed: int = 1) -> dict[str, object]:
    """N random θ run from the five starts (a fall from the first start ends that θ's runs)."""
    rng, w = np.random.default_rng(seed), FeedbackWalker()
    up_first = up_all = walk_all = 0
    for _ in range(n):
        w.set_feedback(scale * rng.standard_normal(10))
        runs = []
        for v0 in V0S:
            runs.append(_rollout(w, v0))
            if runs[0][1]:
                break
        up_first += not runs[0][1]
        up_all += len(runs) == len(V0S) and not any(r[1] for r in runs)
        walk_all += len(runs) == len(V0S) and all(not r[1] and r[2] >= WALK_DISTANCE for r in runs)
    return {"benchmark": "cpg_biped_random_screen", "thetas": n, "scale": scale, "seed": seed,
            "up_from_first_start": up_first, "up_from_all_starts": up_all, "walk_from_all_starts": walk_all}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("seeds", type=int, nargs="*")
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--screen", type=int, default=0, help="screen this many random θ instead")
    args = ap.parse_args(argv)
    if args.screen:
        print(results_line(screen(args.screen), "synergy-cpg-biped"), flush=True)
    for seed in args.seeds:
        print(results_line(trace(seed, args.trials), "synergy-cpg-biped"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
