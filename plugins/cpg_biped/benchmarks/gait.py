"""Analyse learned gaits: return-map eigenvalues (ch. 3.5.4) and robustness walks (ch. 3.6.3).

``python plugins/cpg_biped/benchmarks/gait.py STUDY_DIR [--seeds 0 1 ...] [--samples 1500]`` reads the policies the
reproduction saved (``benchmarks/cpg.py --out STUDY_DIR``: ``<algorithm>_seed<k>.npz``), and for each successful
seed prints one JSON line: 20 s deterministic walks (v0 = 0.05, 0.125, 0.2 m/s) on flat ground, with 150 g on the
right shank, up and down a 1° slope and over a seesaw-like sheet, and the return map on the right touch-down section
(``synergy_cpg_biped.touchdown_map``; for the NGnet learners with the held action and the policy clock in the
state). ``--algorithm pgpe``, ``bo`` or ``cmaes``: the learned θ of the compact feedback, walks and touch-down map
only. The NGnet learners (policy mean) also get the full-state linearised return map's eigenvalues (ch. 3.5.4), the
Lyapunov spectrum of the sampled closed loop as per-stride multipliers (the generalisation of the return map's
eigenvalues to a gait that is no exact periodic orbit; see ``synergy_cpg_biped.analysis``) and the 1-D step-length
return map's slope (as Fig. 3.12).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from numpy.typing import NDArray
from synergy_cpg_biped.analysis import lyapunov_spectrum, printed_return_map, return_map, step_length_map, walk
from synergy_cpg_biped.features import mean_policy, saved_width
from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.model import load_model
from synergy_cpg_biped.touchdown_map import touchdown_map
from synergy_cpg_biped.walker import Walker, WalkerParams

from pipeline.versions import results_line

VERSIONS = ("synergy-cpg-biped", "numba")
"""Recorded with Synergy's key libraries (:func:`pipeline.versions.library_versions`) in every results line."""

FloatArray = NDArray[np.float64]


VARIANTS: dict[str, dict[str, Any]] = {
    "flat": {},
    "shank_150g_right": {"extra_shank_mass": 0.15, "side": "r"},
    "slope_up_1deg": {"slope_deg": 1.0},
    "slope_down_1deg": {"slope_deg": -1.0},
    "seesaw": {"seesaw": (1.0, 1.0, 0.01)},
}
"""seesaw: a 1 m sheet pivoting 1 cm above the floor, its middle 1 m ahead of the start (±1.1° of tilt)."""


def _touchdown_row(w: Walker, policy: Any, samples: int, seed: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        tm = touchdown_map(w, policy, samples=samples, seed=seed)
    except RuntimeError as exc:
        return {"error": str(exc)}
    eig = tm.eigenvalues[np.argsort(-np.abs(tm.eigenvalues))]
    return {"samples": tm.samples, "dims": int(tm.A.shape[0]), "spectral_radius": round(tm.spectral_radius, 4),
            "all_inside_unit_circle": tm.stable, "largest_abs_eigenvalues": [round(float(abs(e)), 4) for e in eig[:6]],
            "residual_rms": round(tm.residual_rms, 5), "stride_s": round(tm.stride_seconds, 4),
            "stride_drift": round(tm.stride_drift, 5), "autonomous": tm.autonomous,
            "wall_s": round(time.perf_counter() - t0, 1)}


def _walks(make: Any, policy: Any, seconds: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kwargs in VARIANTS.items():
        w = make(**kwargs)
        runs = [walk(w, policy, seconds, v0) for v0 in (0.05, 0.125, 0.2)]
        out[name] = {"walked_all": not any(r.fell for r in runs),
                     "fell_at_s": [round(r.seconds, 2) if r.fell else None for r in runs],
                     "speed_m_s": [round(r.speed, 3) for r in runs], "touchdowns": [r.steps for r in runs]}
    return out


def analyse_pgpe(theta: FloatArray, samples: int, seconds: float, seed: int) -> dict[str, Any]:
    """A PGPE gait (the learned mean μ = theta[:10] of the compact feedback): the robustness walks and the
    touch-down return map (autonomous: no policy clock)."""

    def walker(**kwargs: Any) -> FeedbackWalker:
        w = FeedbackWalker(WalkerParams(trial_seconds=seconds), model=load_model(**kwargs))
        w.set_feedback(theta[:N_PARAMS])
        return w

    def zero(x: FloatArray) -> FloatArray:
        return np.zeros(4)

    return {**_walks(walker, zero, seconds), "touchdown_map": _touchdown_row(walker(), zero, samples, seed)}


def analyse(theta: FloatArray, samples: int, seconds: float, seed: int, learn_dt: float,
            maps: bool = True, basis_width: float = 1.0) -> dict[str, Any]:
    policy = mean_policy(theta, basis_width)
    out: dict[str, Any] = {"learn_dt": learn_dt}

    def walker(**kwargs: Any) -> Walker:
        return Walker(WalkerParams(trial_seconds=seconds, learn_dt=learn_dt), model=load_model(**kwargs))

    out.update(_walks(walker, policy, seconds))
    out["touchdown_map"] = _touchdown_row(walker(), policy, samples, seed)
    t0 = time.perf_counter()
    try:
        ly = lyapunov_spectrum(walker(), policy, learning_steps=round(20.0 / learn_dt))  # 20 s, ≈40 strides
        out["lyapunov"] = {"stride_s": round(ly.stride_seconds, 4),
                           "per_stride_multipliers": [round(float(m), 4) for m in ly.multipliers[:6]],
                           "largest_multiplier": round(float(ly.multipliers[0]), 4),
                           "all_inside_unit_circle": bool(ly.multipliers[0] < 1.0),
                           "exponents_per_s": [round(float(e), 4) for e in ly.exponents[:6]],
                           "wall_s": round(time.perf_counter() - t0, 1)}
    except RuntimeError as exc:
        out["lyapunov"] = {"error": str(exc)}
    if not maps:
        return out
    t0 = time.perf_counter()
    try:
        rm = return_map(walker(), policy, samples=samples, seed=seed)
        eig = rm.eigenvalues[np.argsort(-np.abs(rm.eigenvalues))]
        out["return_map"] = {"samples": rm.samples, "spectral_radius": round(rm.spectral_radius, 4),
                             "all_inside_unit_circle": bool(rm.spectral_radius < 1.0),
                             "largest_abs_eigenvalues": [round(float(abs(e)), 4) for e in eig[:6]],
                             "residual_rms": rm.residual_rms, "stride_drift": rm.stride_drift,
                             "autonomous": rm.autonomous,
                             "wall_s": round(time.perf_counter() - t0, 1)}
    except RuntimeError as exc:
        out["return_map"] = {"error": str(exc)}
    try:
        pm = printed_return_map(walker(), policy, walks=samples, seed=seed)
        out["printed_return_map"] = {"samples": pm.samples, "effective_rank": pm.effective_rank,
                                     "spectral_radius": round(pm.spectral_radius, 4),
                                     "all_inside_unit_circle": bool(pm.spectral_radius < 1.0),
                                     "residual_rms": round(pm.residual_rms, 4)}
    except RuntimeError as exc:
        out["printed_return_map"] = {"error": str(exc)}
    try:
        sl = step_length_map(walker(), policy, walks=30, seed=seed)
        out["step_length_map"] = {"slope": round(sl.slope, 4), "fixed_point_m": round(sl.fixed_point, 4),
                                  "pairs": sl.pairs, "residual_rms_m": round(sl.residual_rms, 4),
                                  "stable": bool(abs(sl.slope) < 1.0)}
    except RuntimeError as exc:
        out["step_length_map"] = {"error": str(exc)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("study_dir")
    ap.add_argument("--seeds", type=int, nargs="*", default=None)
    ap.add_argument("--algorithm", default="actor_critic")
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--no-maps", action="store_true",
                    help="walks and Lyapunov multipliers only (skip the fitted return maps and the step-length map)")
    ap.add_argument("--learn-dt", type=float, default=WalkerParams().learn_dt,
                    help="[s] the learning step the policies were trained with (the hold of the feedback)")
    args = ap.parse_args(argv)
    files = sorted(f for f in os.listdir(args.study_dir) if f.startswith(args.algorithm + "_seed"))
    for f in files:
        seed = int(f.split("seed")[1].split(".")[0])
        if args.seeds is not None and seed not in args.seeds:
            continue
        z = np.load(os.path.join(args.study_dir, f))
        if int(z["trials_to_success"]) < 0:
            continue
        if args.algorithm in ("pgpe", "bo", "cmaes"):  # the compact feedback: theta[:10] is the learned θ
            result = analyse_pgpe(z["theta"], args.samples, args.seconds, seed)
        else:
            result = analyse(z["theta"], args.samples, args.seconds, seed, args.learn_dt, maps=not args.no_maps,
                             basis_width=saved_width(z))
        row = {"benchmark": "cpg_biped_gait", "algorithm": args.algorithm, "seed": seed,
               "trials_to_success": int(z["trials_to_success"]), **result}
        print(results_line(row, *VERSIONS), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
