"""Where a CMA-ES run's trials go, trial by trial: what the search was doing before a restart and what it cost.

``python plugins/cpg_biped/benchmarks/es_tail.py SEED ... [--es KEY=VALUE ...] [--out DIR]`` runs
:class:`ESLearner` (its defaults or the overrides; ≤ 1000 trials, on to the walking criterion, as
``benchmarks/cpg.py --walk-distance 1``) and prints one JSON line per seed: trials to the printed and walking
criteria, the restarts (the trial each began at), and per search (between restarts) its trials, generations, first
walking trial, walks, the final σ and the best generation's median objective. With ``--out`` each seed's per-trial
trace is saved as ``es_trace_seed<k>.npz``: kind (0 sample, 1 probe of the mean, 2 re-run of the mean, 3 re-run of
a walking sample), generation, search index, σ, fell, distance. Nothing here changes the learner: the trace is read
from its state before each trial.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from synergy_cpg_biped.es import ESConfig, ESLearner
from synergy_cpg_biped.feedback import FeedbackWalker
from synergy_cpg_biped.learning import WALK_DISTANCE, trials_to_streak

from pipeline.versions import results_line

SAMPLE, PROBE, MEAN_RERUN, SAMPLE_RERUN = 0, 1, 2, 3


def _kind(learner: ESLearner) -> int:
    if learner._sample_theta is not None:
        return SAMPLE_RERUN
    if learner._probe:
        return PROBE
    return MEAN_RERUN if learner._exploiting else SAMPLE


def trace(seed: int, es: ESConfig, trials: int = 1000) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One seed's run and its per-trial trace (module docstring)."""
    learner = ESLearner(FeedbackWalker(), es, seed=seed, success_distance=WALK_DISTANCE)
    rows: list[tuple[int, int, int, float, bool, float]] = []
    falls: list[bool] = []
    dists: list[float] = []
    for _ in range(trials):
        kind, gen, search, sigma = _kind(learner), learner.cma.generation, learner.restarts, learner.cma.sigma
        _, fell, dist, _ = learner.trial()
        rows.append((kind, gen, search, sigma, bool(fell), float(dist)))
        falls.append(bool(fell))
        dists.append(float(dist))
        if trials_to_streak(falls, dists, WALK_DISTANCE):
            break
    arr = {k: np.asarray([r[i] for r in rows]) for i, k in
           enumerate(("kind", "generation", "search", "sigma", "fell", "distance"))}
    walked = ~arr["fell"] & (arr["distance"] >= WALK_DISTANCE)
    searches = []
    for s in range(int(arr["search"].max()) + 1):
        idx = np.flatnonzero(arr["search"] == s)
        w = walked[idx]
        searches.append({"first_trial": int(idx[0]) + 1, "trials": int(idx.size),
                         "generations": int(arr["generation"][idx].max()) + (s < int(arr["search"].max())),
                         "first_walk_trial": int(idx[w][0]) + 1 if w.any() else None, "walks": int(w.sum()),
                         "sample_walks": int((w & (arr["kind"][idx] == SAMPLE)).sum()),
                         "mean_probe_walks": int((w & (arr["kind"][idx] == PROBE)).sum()),
                         "sigma_end": round(float(arr["sigma"][idx][-1]), 4)})
    summary = {"benchmark": "cpg_biped_es_tail", "seed": seed, "trials_run": len(rows),
               "printed": trials_to_streak(falls, dists), "walking": trials_to_streak(falls, dists, WALK_DISTANCE),
               "restarts": learner.restarts, "searches": searches}
    return summary, arr


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("seeds", type=int, nargs="+")
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--es", nargs="*", default=[], metavar="KEY=VALUE", help="ESConfig overrides")
    ap.add_argument("--out", default=None, help="folder for the per-trial traces (.npz)")
    args = ap.parse_args(argv)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from cpg import es_config  # the study script beside this one: the same KEY=VALUE parsing

    es = es_config(args.es)
    for seed in args.seeds:
        summary, arr = trace(seed, es, args.trials)
        print(results_line({**summary, "es_overrides": args.es}, "synergy-cpg-biped"), flush=True)
        if args.out is not None:
            os.makedirs(args.out, exist_ok=True)
            saved: dict[str, Any] = arr
            np.savez_compressed(os.path.join(args.out, f"es_trace_seed{seed}.npz"), **saved)
    return 0


if __name__ == "__main__":
    sys.exit(main())
