"""CPG biped benchmarks: per-step cost vs bare mj_step, and a seeds reproduction of trials-to-success (ch. 3.5.3).

``python plugins/cpg_biped/benchmarks/cpg.py`` prints the speed rows; ``--seeds N --trials T --budget S`` adds the
reproduction (stops at the time budget and reports how far it got). Run with OPENBLAS_NUM_THREADS=1 for one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Iterator
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np
from synergy_cpg_biped.bo import BOConfig, BOLearner
from synergy_cpg_biped.cpg import CPGParams
from synergy_cpg_biped.es import ESConfig, ESLearner
from synergy_cpg_biped.feedback import FeedbackWalker
from synergy_cpg_biped.learning import CPGLearner, LearningConfig, trials_to_streak
from synergy_cpg_biped.pgpe import PGPELearner
from synergy_cpg_biped.walker import ReferenceWalker, Walker, WalkerParams

from pipeline.versions import results_line

VERSIONS = ("synergy-cpg-biped", "numba")
"""Recorded with Synergy's key libraries (:func:`pipeline.versions.library_versions`) in every results line."""


class _Recording(Walker):
    """A walker that logs the servo targets of every control step, one list per trial."""

    def __init__(self) -> None:
        super().__init__()
        self.log: list[list[np.ndarray]] = []

    def reset(self, rng: np.random.Generator | None = None, v0: float | None = None) -> np.ndarray:
        self.log.append([])
        return super().reset(rng, v0)

    def control_step(self) -> None:
        super().control_step()
        self.log[-1].append(self.data.ctrl.copy())


def _random_trials(w: Walker, trials: int) -> tuple[float, int]:
    """``trials`` trials of random held actions (seed 0) after one untimed warm-up trial (compilation, caches);
    returns (seconds, learning steps)."""
    elapsed, steps = 0.0, 0
    for warm in (True, False):
        rng = np.random.default_rng(0)
        steps, t0 = 0, time.perf_counter()
        for _ in range(1 if warm else trials):
            w.reset(rng)
            done = False
            while not done:
                _, _, done = w.advance(0.5 * rng.standard_normal(4))
                steps += 1
        elapsed = time.perf_counter() - t0
        if warm and isinstance(w, _Recording):
            w.log.clear()
    return elapsed, steps


def speed_rows(trials: int = 20) -> list[dict[str, Any]]:
    """Per-learning-step cost of the controlled robot against bare ``mj_step`` on the same trajectories.

    The baseline replays the servo targets the compiled controller produced, control step by control step, with
    nothing but ``mj_step`` calls (the same trajectories, contacts included). The reference Python controller runs
    the same trials (bit-identical; the learning-step count is checked).
    """
    w = Walker()
    ctrl_s, steps = _random_trials(w, trials)
    rec = _Recording()
    _random_trials(rec, trials)
    rng = np.random.default_rng(0)
    replay = Walker()
    m, d = replay.model, replay.data
    n_calls, t0 = 0, time.perf_counter()
    for targets in list(rec.log):
        replay.reset(rng)
        for c in targets:
            d.ctrl[:] = c
            mujoco.mj_step(m, d, nstep=replay.nstep)
        n_calls += len(targets)
    bare = (time.perf_counter() - t0) / (n_calls * replay.nstep)
    phys_per_learn = w.n_ctrl * w.nstep
    ctrl = ctrl_s / steps
    rows: list[dict[str, Any]] = [{"benchmark": "cpg_biped", "figure": "bare mj_step (replayed servo targets, same "
                                   "trajectories)", "us_per_physics_step": bare * 1e6,
                                   "real_time_factor": m.opt.timestep / bare}]
    rows.append({"benchmark": "cpg_biped", "figure": "controller + physics (no learning), compiled controller",
                 "us_per_learn_step": ctrl * 1e6, "us_per_physics_step": ctrl / phys_per_learn * 1e6,
                 "real_time_factor": w.dt / ctrl, "slowdown_vs_bare": ctrl / phys_per_learn / bare})
    ref_s, ref_steps = _random_trials(ReferenceWalker(), trials)
    if ref_steps != steps:
        raise RuntimeError(f"the reference controller's trials differ: {ref_steps} learning steps, not {steps}")
    ref = ref_s / steps
    rows.append({"benchmark": "cpg_biped", "figure": "controller + physics (no learning), reference Python controller",
                 "us_per_learn_step": ref * 1e6, "real_time_factor": w.dt / ref,
                 "slowdown_vs_bare": ref / phys_per_learn / bare, "compiled_speedup": ref / ctrl})
    wc = Walker(WalkerParams(policy_rate="control"))
    wc.set_mean(0.1 * np.random.default_rng(1).standard_normal((wc.n_features, 4)))
    cc_s, cc_steps = _random_trials(wc, trials)
    cc = cc_s / cc_steps
    rows.append({"benchmark": "cpg_biped", "figure": "controller + physics, policy rate 'control' (NGnet mean "
                 "every 2 ms)", "us_per_learn_step": cc * 1e6, "real_time_factor": wc.dt / cc,
                 "slowdown_vs_bare": cc / phys_per_learn / bare})
    for alg in ("actor_critic", "value_function"):
        learner = CPGLearner(Walker(), alg, seed=0)
        learner.run(1)  # warm-up
        t0 = time.perf_counter()
        res = learner.run(trials)
        el = time.perf_counter() - t0
        rows.append({"benchmark": "cpg_biped", "figure": f"learning trial ({alg})", "trials": trials,
                     "s_per_trial": el / trials, "mean_trial_sim_s": res.env_steps * w.dt / trials,
                     "us_per_learn_step": el / res.env_steps * 1e6, "real_time_factor": res.env_steps * w.dt / el,
                     "slowdown_vs_bare": el / (res.env_steps * phys_per_learn) / bare})
    return rows


Learners = CPGLearner | PGPELearner | BOLearner | ESLearner


def make_learner(algorithm: str, wparams: WalkerParams, params: LearningConfig, seed: int,
                 success_distance: float, bo: BOConfig | None = None, es: ESConfig | None = None) -> Learners:
    """The study's learner: CMA-ES, Bayesian optimisation or PGPE on the compact feedback, or the NGnet
    actor-critic / value-function baseline."""
    if algorithm == "cmaes":
        return ESLearner(FeedbackWalker(wparams), es, seed=seed, success_distance=success_distance)
    if algorithm == "bo":
        return BOLearner(FeedbackWalker(wparams), bo, seed=seed, success_distance=success_distance)
    if algorithm == "pgpe":
        return PGPELearner(FeedbackWalker(wparams), seed=seed, success_distance=success_distance)
    return CPGLearner(Walker(wparams), algorithm, params=params, seed=seed, success_distance=success_distance)


def _critic(learner: Learners) -> np.ndarray:
    return learner.critic_weights if isinstance(learner, CPGLearner) else np.zeros(0)


def _until(trials: int, deadline: float) -> Iterator[int]:
    """Trial indices 0..trials−1, stopping once ``time.perf_counter()`` passes ``deadline``."""
    for i in range(trials):
        if time.perf_counter() > deadline:
            return
        yield i


def reproduction(seeds: int, trials: int, budget: float, algorithm: str = "actor_critic", first_seed: int = 0,
                 out: str | None = None, beta_mu: float | None = None, tau_factor: float = 1.0,
                 z0_factor: float = 1.0, learn_dt: float | None = None,
                 policy_rate: str = "learn", v_max: float | None = None,
                 sigma: tuple[float, float, float] | None = None, trial_seconds: float | None = None,
                 basis_width: float = 1.0, walk_distance: float = 0.0,
                 bo: BOConfig | None = None, es: ESConfig | None = None) -> dict[str, Any]:
    """N seeds × up to ``trials`` trials, stopping each at success; halts at ``budget`` seconds overall.

    With ``out`` (a folder), each seed's per-trial returns, falls and the final policy mean are saved as
    ``<algorithm>_seed<k>.npz`` (for Fig. 3.5 and the gait analysis). ``beta_mu`` overrides β^μ (for the
    value-function baseline: its actor rate η). ``tau_factor``/``z0_factor`` scale τ_CPG, τ'_CPG and z_0 (the ±25 %
    study of ch. 3.5.3). ``policy_rate`` is the walker's (``"learn"``: the action held per learning step;
    ``"control"``: the mean evaluated every control step, the noise held). ``sigma`` = (β^σ, σ_max, σ at the
    start) learns σ (default: σ fixed at 0.3). ``basis_width``: the NGnet's Gaussian width in grid spacings.
    """
    cpg = CPGParams().scaled(factor_tau=tau_factor, factor_z0=z0_factor)
    if v_max is not None:
        cpg = dataclasses.replace(cpg, v_max=v_max)
    wparams = WalkerParams(cpg=cpg, policy_rate=policy_rate, learn_dt=WalkerParams().learn_dt if learn_dt is None
                           else learn_dt, trial_seconds=WalkerParams().trial_seconds if trial_seconds is None
                           else trial_seconds)
    params = LearningConfig(basis_width=basis_width)
    if beta_mu is not None:
        params = dataclasses.replace(params, beta_mu=beta_mu)
    if sigma is not None:
        beta_sigma, sigma_max, sigma0 = sigma
        params = dataclasses.replace(params, beta_sigma=beta_sigma, sigma_max=sigma_max,
                                     ws_init=float(-np.log(sigma_max / sigma0 - 1.0)))
    start, results = time.perf_counter(), []
    # with walk_distance > 0 a seed runs on to the walking criterion (10 successive trials without a fall that each
    # travel walk_distance); the printed criterion is recounted from the same record (it is met first)
    for seed in range(first_seed, first_seed + seeds):
        if time.perf_counter() - start > budget:
            break
        learner = make_learner(algorithm, wparams, params, seed, walk_distance, bo, es)
        t_seed = time.perf_counter()
        # the learner's own success rule (10 in a row); the iterable stops early at the time budget
        res = learner.run_iter(_until(trials, start + budget), stop_at_success=True)
        done_at, n, falls, steps = (trials_to_streak(res.falls, res.distances), len(res.returns), int(sum(res.falls)),
                                    res.env_steps)
        walked_at = res.trials_to_success if walk_distance > 0 else None
        wall = time.perf_counter() - t_seed
        if res.trials_to_success is None and n < trials:  # cut off by the time budget: neither success nor failure
            print(results_line({"benchmark": "cpg_biped_seed_cut", "algorithm": algorithm, "seed": seed,
                                "trials_run": n}, *VERSIONS), flush=True)
            break
        results.append({"seed": seed, "trials_run": n, "falls": falls, "trials_to_success": done_at,
                        "walk_distance_m": walk_distance, "trials_to_walking": walked_at,
                        "wall_s": round(wall, 2), "s_per_trial": round(wall / max(n, 1), 4),
                        "sim_s": round(steps * learner.walker.dt, 1),
                        **({"exploited": learner.exploited} if isinstance(learner, BOLearner | ESLearner) else {}),
                        **({"restarts": learner.restarts} if isinstance(learner, ESLearner) else {})})
        print(results_line({"benchmark": "cpg_biped_seed", "algorithm": algorithm, **results[-1]}, *VERSIONS),
              flush=True)
        if out is not None:
            os.makedirs(out, exist_ok=True)
            np.savez_compressed(os.path.join(out, f"{algorithm}_seed{seed}.npz"), returns=np.asarray(res.returns),
                                falls=np.asarray(res.falls), theta=learner.theta,
                                distances=np.asarray(res.distances),
                                critic=_critic(learner), trials_to_success=-1 if done_at is None else done_at,
                                policy_rate=policy_rate, learn_dt=wparams.learn_dt,
                                basis_width=params.basis_width)
    ok = [r["trials_to_success"] for r in results if r["trials_to_success"] is not None]
    walked = [r["trials_to_walking"] for r in results if r["trials_to_walking"] is not None]
    walls = [r["wall_s"] for r in results]
    return {"benchmark": "cpg_biped_reproduction", "algorithm": algorithm, "beta_mu": params.beta_mu,
            "tau_factor": tau_factor, "z0_factor": z0_factor, "learn_dt": wparams.learn_dt,
            "policy_rate": policy_rate, "v_max": cpg.v_max, "beta_sigma": params.beta_sigma,
            "sigma_max": params.sigma_max, "trial_seconds": wparams.trial_seconds,
            "basis_width": params.basis_width,
            "seeds_run": len(results),
            "max_trials": trials, "share_succeeding": len(ok) / max(len(results), 1),
            "median_trials_to_success": float(np.median(ok)) if ok else None,
            "mean_trials_to_success": float(np.mean(ok)) if ok else None,
            "dissertation_mean": 1064 if algorithm == "value_function" else 181,
            "walk_distance_m": walk_distance,
            "bo": dataclasses.asdict(bo or BOConfig()) if algorithm == "bo" else None,
            "es": dataclasses.asdict(es or ESConfig()) if algorithm == "cmaes" else None,
            "share_walking": len(walked) / max(len(results), 1) if walk_distance > 0 else None,
            "median_trials_to_walking": float(np.median(walked)) if walked else None,
            "mean_trials_to_walking": float(np.mean(walked)) if walked else None,
            "mean_wall_s_per_run": float(np.mean(walls)) if walls else None,
            "mean_s_per_trial": float(np.sum(walls) / max(sum(r["trials_run"] for r in results), 1)),
            "elapsed_s": time.perf_counter() - start}


def overrides(cls: type[Any], pairs: list[str], flag: str) -> Any:
    """``cls()`` (a config dataclass) with ``KEY=VALUE`` overrides, each value parsed as the field's type."""
    values: dict[str, Any] = {}
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    for pair in pairs:
        key, _, text = pair.partition("=")
        if key not in types:
            raise SystemExit(f"{flag} {pair}: no {cls.__name__} field {key!r} (fields: {', '.join(types)})")
        kind = types[key]
        values[key] = text.lower() in ("1", "true", "yes") if kind == "bool" else int(text) if kind == "int" \
            else text if kind == "str" else float(text)
    return cls(**values)


def bo_config(pairs: list[str]) -> BOConfig:
    """BOConfig with ``KEY=VALUE`` overrides (each value parsed as the field's type)."""
    out: BOConfig = overrides(BOConfig, pairs, "--bo")
    return out


def es_config(pairs: list[str]) -> ESConfig:
    """ESConfig with ``KEY=VALUE`` overrides (each value parsed as the field's type)."""
    out: ESConfig = overrides(ESConfig, pairs, "--es")
    return out


def run() -> list[dict[str, Any]]:
    """Speed rows (the benchmarks-package entry point)."""
    return speed_rows()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=0)
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--budget", type=float, default=600.0, help="[s] wall-time budget of the reproduction")
    ap.add_argument("--algorithm", default="actor_critic", choices=["cmaes", "bo", "pgpe", "actor_critic",
                                                                  "value_function"])
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--beta-mu", type=float, default=None, help="override β^μ (default: LearningConfig)")
    ap.add_argument("--tau-factor", type=float, default=1.0, help="scale τ_CPG and τ'_CPG (ch. 3.5.3: 0.75, 1.25)")
    ap.add_argument("--z0-factor", type=float, default=1.0, help="scale z_0 (ch. 3.5.3: 0.75, 1.25)")
    ap.add_argument("--learn-dt", type=float, default=None, help="[s] learning step (default: WalkerParams)")
    ap.add_argument("--v-max", type=float, default=None, help="feedback ceiling v_max of eq. 3.4 (default 1.0)")
    ap.add_argument("--policy-rate", default="learn", choices=["learn", "control"],
                    help="hold the whole action per learning step, or evaluate the mean every control step")
    ap.add_argument("--sigma", type=float, nargs=3, default=None, metavar=("BETA_SIGMA", "SIGMA_MAX", "SIGMA0"),
                    help="learn σ: β^σ, the bound σ_max and the start σ0 < σ_max (default: σ fixed at 0.3)")
    ap.add_argument("--trial-seconds", type=float, default=None, help="[s] trial length (default: WalkerParams, 10)")
    ap.add_argument("--basis-width", type=float, default=1.0, help="NGnet Gaussian width in grid spacings (1)")
    ap.add_argument("--walk-distance", type=float, default=0.0,
                    help="[m] also count trials to 10 successive trials that each walked this far (runs on to it)")
    ap.add_argument("--bo", nargs="*", default=[], metavar="KEY=VALUE",
                    help="BOConfig overrides for --algorithm bo (e.g. xi=0.05 ard=true)")
    ap.add_argument("--es", nargs="*", default=[], metavar="KEY=VALUE",
                    help="ESConfig overrides for --algorithm cmaes (e.g. popsize=16 sigma_init=0.5)")
    ap.add_argument("--out", default=None, help="folder for per-seed learning curves and policies (.npz)")
    args = ap.parse_args(argv)
    if not args.no_speed:
        for row in run():
            print(results_line(row, *VERSIONS), flush=True)
    if args.seeds:
        summary = reproduction(args.seeds, args.trials, args.budget, args.algorithm, args.first_seed, args.out,
                               args.beta_mu, args.tau_factor, args.z0_factor, args.learn_dt,
                               args.policy_rate, args.v_max, None if args.sigma is None else tuple(args.sigma),
                               args.trial_seconds, args.basis_width, args.walk_distance, bo_config(args.bo),
                               es_config(args.es))
        print(results_line(summary, *VERSIONS), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
