"""Ball punching (ch. 4.5): episode cost, real-time factor vs bare ``mj_step``, physics-step choice, baseline
momentum; and (:func:`learning`) a learning run's deterministic momentum against the baseline.

Run ``python -m benchmarks.punch`` (the quick part; ``quick``: 0.5 ms only), ``python -m benchmarks.punch learn
500`` (a learning run of 500 episodes, minutes) or ``python -m benchmarks.punch seeds 5 2500 runs/punch-seeds``
(the acceptance study: 5 seeds × 2500 episodes on two processes; finished seeds are kept and an interrupted one
resumes when the same command runs again; a fifth argument is the first seed, e.g. ``seeds 5 1000
runs/punch-fresh 100`` for seeds 100-104, and ``key=value`` arguments set learn options, e.g.
``stop_at_target=true`` or ``pgpe.sigma_update=additive``;
``python -m benchmarks.punch progress runs/punch-fresh`` says how far a running study has got, from its checkpoints;
``python -m benchmarks.punch ship runs/punch-fresh/seed-N "COMMAND"`` ships that seed's policy with the robot;
``python -m benchmarks.punch replay CHECKPOINT SEED`` replays a checkpoint's PGPE updates from its returns: how its
exploration std and step evolved, beside the noise-only drift, seconds and no simulation).
Every figure is at the learner's defaults (the closed ZMP loop of ch. 4.3, PGPE σ = 0.01) unless a row says
``com_control = "filter"``. Pin one core for the per-core figures,
e.g. ``taskset -c 0``; BLAS threads are limited to one below before numpy loads.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys
import time
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np

from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.learner import PunchLearner, PunchLearnerConfig
from plugins.punch.options import PunchEnvConfig

DISSERTATION_BASELINE = 0.037
DISSERTATION_LEARNED = 0.085


def _episode(physics_dt: float, repeat: int = 2, com_control: Literal["filter", "zmp"] = "zmp") -> dict[str, Any]:
    robot = load_robot("hoap2")
    env = PunchEnv(robot, PunchEnvConfig(physics_dt=physics_dt, com_control=com_control))
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        ret = run_episode(env, lambda x: 0.0, record=True)
        best = min(best, time.perf_counter() - start)
    rec = env.record
    assert rec is not None
    sole_rise = max(float(np.max(env.sim.sole_corners(side)[:, 2])) for side in (0, 1))
    # the learner's episode (no recording), then bare mj_step of the same model (robot + ball) from the same
    # start, same number of steps, each the best of ``repeat``
    learn, learn_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        run_episode(env, lambda x: 0.0)
        learn, learn_cpu = min(learn, time.perf_counter() - start), min(learn_cpu, time.process_time() - cpu)
    steps = round(env.settings.duration / physics_dt)
    bare, bare_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        env.sim.reset(env.q0)
        start, cpu = time.perf_counter(), time.process_time()
        mujoco.mj_step(env.sim.model, env.sim.data, nstep=steps)
        bare, bare_cpu = min(bare, time.perf_counter() - start), min(bare_cpu, time.process_time() - cpu)
    return {"benchmark": "punch_episode", "com_control": com_control, "physics_dt_s": physics_dt,
            "load_1min": os.getloadavg()[0], "episode_wall_s": best, "learning_episode_wall_s": learn,
            "learning_overhead": learn / bare, "learning_episode_cpu_s": learn_cpu, "bare_mj_step_cpu_s": bare_cpu,
            "learning_overhead_cpu": learn_cpu / bare_cpu,
            "sim_s": env.settings.duration, "rtf_controlled": env.settings.duration / best,
            "rtf_bare_mj_step": env.settings.duration / bare, "controller_overhead": best / bare,
            "baseline_momentum_kg_m_s": env.ball_momentum, "baseline_return": ret, "hit_time_s": env.hit_time,
            "min_zmp_margin_mm": 1000 * float(np.nanmin(rec.margin)), "sole_corner_max_z_mm": 1000 * sole_rise,
            "fell_or_jumped": env.fell or env.jumped}


def run() -> list[dict[str, Any]]:
    """Per-episode wall time, RTF controlled vs bare mj_step, and the zero-CoM-motion baseline, at 0.2/0.5/1 ms
    through the closed ZMP loop (the default), and at 0.5 ms through the speed filter (issue #24's goals at 0.5 ms:
    controller_overhead ≤ 2 with the filter, ≤ 2.5 with the ZMP loop).

    ``controller_overhead`` is the recorded episode (the executor's rollout, synced copies for logging) over bare
    ``mj_step``; ``learning_overhead`` the same for the learner's episode (no recording); ``*_cpu_s`` and
    ``learning_overhead_cpu`` are the same in process CPU time, which a loaded machine disturbs less than wall
    time (``load_1min`` says how loaded it was)."""
    rows = [_episode(dt) for dt in (0.0002, 0.0005, 0.001)]
    ref = rows[0]["baseline_momentum_kg_m_s"]
    for row in rows:
        row["momentum_vs_0.2ms"] = row["baseline_momentum_kg_m_s"] / ref if ref else float("nan")
        row["dissertation_baseline_kg_m_s"] = DISSERTATION_BASELINE
    return [*rows, _episode(0.0005, com_control="filter")]


def learning(episodes: int = 300, seed: int = 0, extras: str = "") -> list[dict[str, Any]]:
    """A learning run of ``episodes``: the deterministic learned momentum and its ratio to the baseline."""
    from pathlib import Path

    ctx = StageContext(seed=seed, extras_dir=Path(extras) if extras else None, show_progress=False)
    start = time.perf_counter()
    policy = PunchLearner(PunchLearnerConfig(episodes=episodes)).learn(None, ctx)
    wall = time.perf_counter() - start
    base, learned = policy.config["baseline_momentum"], policy.config["learned_momentum"]
    curve = np.asarray(policy.learning_curve)
    mom = np.asarray(policy.config["momentum_per_episode"])
    k = min(50, len(curve))
    return [{"benchmark": "punch_learning", "episodes": episodes, "seed": seed, "wall_s": wall,
             "wall_per_episode_s": wall / episodes, "baseline_momentum_kg_m_s": base,
             "learned_momentum_kg_m_s": learned, "ratio": learned / base if base else float("nan"),
             "first_50_mean_return": float(curve[:k].mean()), "last_50_mean_return": float(curve[-k:].mean()),
             "first_50_mean_momentum": float(mom[:k].mean()), "last_50_mean_momentum": float(mom[-k:].mean()),
             "dissertation": f"{DISSERTATION_BASELINE} -> {DISSERTATION_LEARNED} in ~3000 episodes"}]


def _mean_reaches(rows: list[dict[str, Any]], target: float) -> int | None:
    """The first evaluation point at which the seeds' mean ratio of the *learned* policy (the best evaluation so
    far, contact kept: what ``keep_best`` returns) reaches ``target``; None if it never does."""
    points = sorted({e for r in rows for e, _ in r["evaluations"]})
    for p in points:
        best = [max((m for e, m in r["evaluations"] if e <= p), default=0.0) for r in rows]
        if best and float(np.mean(best)) >= target:
            return p
    return None


def seeds(n_seeds: int = 5, episodes: int = 1000, out_dir: str = "runs/punch-seeds", workers: int = 2,
          first_seed: int = 0, **learn: Any) -> list[dict[str, Any]]:
    """The acceptance study: ``n_seeds`` learning runs of ``episodes`` (seeds ``first_seed`` on; the mean policy
    evaluated every 50), through the batch executor (``workers`` processes; resumable: finished seeds are kept in
    ``out_dir`` and an interrupted one continues from its checkpoint when the same study runs again; a longer
    ``episodes`` is another config, which learns each seed anew: continue one seed with ``synergy learn ... --set
    resume=<seed folder>/05_learn/checkpoint.npz``).

    Per seed: the final mean policy's momentum and ratio to the baseline, whether it lost ground contact, and the
    first evaluation at ×2.3; then the summary over seeds beside the dissertation's ×2.3 in ~3000 episodes.
    """
    import json as _json
    from pathlib import Path

    from pipeline.batch.seeds import run_seeds

    start = time.perf_counter()
    runs = run_seeds({"plugin": "punch", "episodes": episodes, **learn}, range(first_seed, first_seed + n_seeds),
                     out_dir, workers=workers)
    wall = time.perf_counter() - start
    rows: list[dict[str, Any]] = []
    for run_row in runs:
        if run_row.get("status") != "ok":
            rows.append({"benchmark": "punch_seed", **run_row})
            continue
        cfg = _json.loads((Path(run_row["folder"]) / "meta.json").read_text())["fields"]["config"]
        base, learned = cfg["baseline_momentum"], cfg["learned_momentum"]
        rows.append({"benchmark": "punch_seed", "seed": run_row["seed"], "episodes": episodes,
                     "episodes_run": len(cfg["momentum_per_episode"]),
                     "baseline_momentum_kg_m_s": base, "learned_momentum_kg_m_s": learned,
                     "ratio": learned / base, "final_lost_contact": cfg["final_lost_contact"],
                     "episodes_to_x2.3": cfg["episodes_to_target"],
                     "best_evaluation_ratio": max((e["momentum"] for e in cfg["evaluations"]), default=0.0) / base,
                     "evaluations": [(e["episodes"], 0.0 if e["lost_contact"] else e["momentum"] / base)
                                     for e in cfg["evaluations"]]})
    ok = [r for r in rows if "ratio" in r]
    mean_at = _mean_reaches(ok, PunchLearnerConfig().target_ratio)
    reached = sorted(r["episodes_to_x2.3"] for r in ok if r["episodes_to_x2.3"] is not None)
    ratios = np.array([r["ratio"] for r in ok])
    rows.append({"benchmark": "punch_seeds_summary", "seeds": n_seeds, "episodes": episodes, "wall_s": wall,
                 "workers": workers, "final_ratio_mean": float(ratios.mean()) if len(ok) else None,
                 "final_ratio_min": float(ratios.min()) if len(ok) else None,
                 "final_momentum_mean_kg_m_s": float(np.mean([r["learned_momentum_kg_m_s"] for r in ok]))
                 if ok else None,
                 "final_momentum_std_kg_m_s": float(np.std([r["learned_momentum_kg_m_s"] for r in ok])) if ok else None,
                 "seeds_reaching_x2.3": len(reached), "episodes_to_x2.3_median": float(np.median(reached))
                 if reached else None, "episodes_to_x2.3_max": max(reached) if reached else None,
                 "seeds_mean_reaches_x2.3_at_episode": mean_at,
                 "any_final_lost_contact": any(r["final_lost_contact"] for r in ok),
                 "dissertation": f"{DISSERTATION_BASELINE} -> {DISSERTATION_LEARNED} (x2.3, sd 0.005) in ~3000"})
    return rows


def progress(out_dir: str = "runs/punch-seeds", target: float = 2.3) -> list[dict[str, Any]]:
    """How far each seed of a running (or stopped) :func:`seeds` study has got, from its last checkpoint.npz
    (written every 100 episodes to ``seed-N/05_learn.checkpoint/``, which a stopped study keeps and a rerun of the
    same ``seeds`` command continues from): episodes done, the evaluations' ratios to the first evaluation (θ = 0, the
    CoM held still: the baseline), the best ratio with ground contact kept and the first evaluation at ``target``.
    A finished seed reads from its policy instead (its final figures: :func:`seeds`)."""
    import json as _json
    from pathlib import Path

    rows: list[dict[str, Any]] = []
    for folder in sorted(Path(out_dir).glob("seed-*"), key=lambda f: int(f.name.split("-")[1])):
        seed = int(folder.name.split("-")[1])
        done = folder / "05_learn" / "meta.json"
        if done.is_file():
            cfg = _json.loads(done.read_text())["fields"]["config"]
            evaluations = [(e["episodes"], e["momentum"], e["lost_contact"]) for e in cfg["evaluations"]]
            episodes, status = len(cfg["momentum_per_episode"]), "finished"
            final = {"learned_momentum_kg_m_s": cfg["learned_momentum"],
                     "ratio": cfg["learned_momentum"] / cfg["baseline_momentum"],
                     "final_lost_contact": cfg["final_lost_contact"]}
        else:
            ckpt = _last_checkpoint(folder)
            if ckpt is None:
                rows.append({"benchmark": "punch_seed_progress", "seed": seed, "episodes_done": 0,
                             "status": "no checkpoint yet"})
                continue
            with np.load(ckpt) as z:
                episodes = len(z["curve"])
                evaluations = [(int(e), float(m), bool(j)) for e, m, j in _json.loads(str(z["evaluations"]))]
            status, final = "running or stopped", {}
        base = evaluations[0][1] if evaluations and evaluations[0][0] == 0 else float("nan")
        ratios = [(e, 0.0 if lost else m / base) for e, m, lost in evaluations]
        reached = [e for e, r in ratios if r >= target]
        rows.append({"benchmark": "punch_seed_progress", "seed": seed, "status": status, "episodes_done": episodes,
                     "baseline_momentum_kg_m_s": base, **final, "best_evaluation_ratio": max(r for _, r in ratios),
                     f"episodes_to_x{target}": reached[0] if reached else None, "evaluations": ratios})
    return rows


def _last_checkpoint(seed_folder: Path) -> Path | None:
    """A seed's checkpoint of its unfinished learn stage: ``05_learn.checkpoint/checkpoint.npz`` (the runner's, kept
    through interruptions), else the newest in a ``.05_learn.tmp-*`` folder (a study on code before it); None."""
    kept = seed_folder / "05_learn.checkpoint" / "checkpoint.npz"
    if kept.is_file():
        return kept
    older = sorted(seed_folder.glob(".05_learn.tmp-*/checkpoint.npz"), key=lambda c: c.stat().st_mtime)
    return older[-1] if older else None


def replay(checkpoint: str, seed: int, rule: Literal["log", "additive"] = "additive", every: int = 250,
           null_trials: int = 5) -> list[dict[str, Any]]:
    """Why a seed learns slowly, without simulating: replay the PGPE updates of a checkpoint (a run at the PGPE
    defaults but for the std ``rule``; 0.4's was ``additive``) from its stored returns and seed. The replay must
    end at the checkpoint's mean and std bit for bit (``replay_matches``). Every ``every`` episodes: the std's
    median, the returns' std over PGPE's window, the share of updates in which ``min_scale`` bounds the scale, the
    mean's step per pair; then the null model: the same returns fed to ``null_trials`` independent perturbation
    streams (returns that say nothing about ε), whose std medians are noise-driven drift alone."""
    from pipeline.learning import PGPE
    from plugins.punch.options import PgpeConfig

    cfg = PgpeConfig(sigma_update=rule)
    with np.load(checkpoint) as z:
        curve, theta, std = np.asarray(z["curve"]), np.asarray(z["theta"]), np.asarray(z["weights"])

    def run(rng: np.random.Generator) -> tuple[PGPE, list[tuple[float, float, bool, float]]]:
        pgpe = PGPE(theta.size, cfg.sigma, cfg.rate, cfg.sigma_rate, sigma_update=cfg.sigma_update)
        history: list[float] = []
        per_pair = []
        for k in range(0, len(curve) - 1, 2):
            eps = pgpe.sample(rng)
            history += [float(curve[k]), float(curve[k + 1])]
            spread = float(np.std(history[-pgpe.window:]))
            step = pgpe.update(eps, curve[k], curve[k + 1], history)
            per_pair.append((float(np.median(pgpe.std)), spread, spread < pgpe.min_scale, float(np.linalg.norm(step))))
        return pgpe, per_pair

    pgpe, per_pair = run(np.random.default_rng(seed))
    rows: list[dict[str, Any]] = [{"benchmark": "punch_replay", "checkpoint": checkpoint, "seed": seed, "rule": rule,
                                   "episodes": len(curve), "replay_matches": bool(np.array_equal(pgpe.mean, theta)
                                                                                   and np.array_equal(pgpe.std, std))}]
    for end in range(every, len(curve) + 1, every):
        part = per_pair[(end - every) // 2: end // 2]
        fell = curve[end - every: end] < 0
        rows.append({"benchmark": "punch_replay_window", "seed": seed, "episodes": end,
                     "std_median": part[-1][0], "return_std_mean": float(np.mean([p[1] for p in part])),
                     "min_scale_binds_share": float(np.mean([p[2] for p in part])),
                     "mean_step_norm": float(np.mean([p[3] for p in part])), "negative_returns": int(fell.sum())})
    null = [run(np.random.default_rng(10_000 + i))[1] for i in range(null_trials)]
    for end in range(every, len(curve) + 1, every):
        rows.append({"benchmark": "punch_replay_null", "seed": seed, "rule": rule, "episodes": end,
                     "null_std_medians": [trial[end // 2 - 1][0] for trial in null],
                     "actual_std_median": per_pair[end // 2 - 1][0]})
    return rows


def _provenance(policy: Any, command: str, learner_version: str, **more: Any) -> dict[str, Any]:
    from pipeline.versions import library_versions

    c = policy.config
    return {"command": command, "seed": policy.seed, "episodes": len(policy.learning_curve),
            "versions": library_versions(), "learner_version": learner_version,
            "com_control": c["env"]["com_control"], "pgpe_sigma": c["pgpe"]["sigma"],
            "baseline_momentum_kg_m_s": c["baseline_momentum"], "learned_momentum_kg_m_s": c["learned_momentum"],
            "ratio": c["learned_momentum"] / c["baseline_momentum"], "episodes_to_x2.3": c["episodes_to_target"],
            "kept_evaluation_at_episode": c["kept_evaluation_at_episode"], **more}


def _write_shipped(target: Any, row: dict[str, Any]) -> None:
    """provenance.json and a README.md beside the shipped policy, both from ``row``."""
    import json as _json

    from plugins.punch.shipped import PROVENANCE

    (target / PROVENANCE).write_text(_json.dumps(row, indent=2) + "\n")
    versions = ", ".join(f"{k} {v}" for k, v in row["versions"].items())
    stopped = (f"- the study was stopped at episode {row['stopped_at_episode']} of this seed: its checkpoint, "
               "continued for no further episodes by the punch learner's `resume`, gave this artifact\n"
               if "stopped_at_episode" in row else "")
    kept = row["kept_evaluation_at_episode"]
    which = (f"the mean policy evaluated after episode {kept}, the best with ground contact kept" if kept is not None
             else "the last mean policy, the best evaluated one")
    reached = row["episodes_to_x2.3"]
    (target / "README.md").write_text(f"""# The shipped punch policy of this robot

A policy artifact (`meta.json` + `arrays.npz`, as the learn stage writes them; `synergy execute` reads the folder)
learned by the 5-seed study of `benchmarks/punch.py`, and `provenance.json` (read by `plugins/punch/shipped.py`).
`synergy demo` executes it after its own short learning run (`[execute] shipped_policy = true`), and its summary
and report say so.

- command: `{row["command"]}`; then `python -m benchmarks.punch {"ship-checkpoint" if stopped else "ship"}
  <run folder>/seed-{row["seed"]} "<command>"` copied it here
- seed {row["seed"]}, {row["episodes"]} PGPE episodes (punch learner {row["learner_version"]}, `com_control =
  "{row["com_control"]}"`, σ = {row["pgpe_sigma"]}; the other options at their defaults: `meta.json` holds them all)
- ball momentum: baseline (CoM held still) {row["baseline_momentum_kg_m_s"]:.4f} kg·m/s, learned
  {row["learned_momentum_kg_m_s"]:.4f} kg·m/s, **×{row["ratio"]:.2f}** (dissertation: 0.037 → 0.085 kg·m/s, ×2.3,
  in about 3000 episodes); first evaluation at ×2.3: {reached if reached is not None else "not reached"}
- versions: {versions}
- which policy: {which} (`keep_best`)
{stopped}
The study's rows: `docs/results/` (its README).
""")


def ship(seed_folder: str, command: str, dest: str = "") -> dict[str, Any]:
    """Copy a finished seed's policy (``<seed_folder>/05_learn``: meta.json, arrays.npz, unchanged, so its content
    hash still checks) into its robot's ``punch_policy/`` (or ``dest``) with ``provenance.json``: ``command``, the
    seed, episodes, library versions and the policy's own figures (:mod:`plugins.punch.shipped` reads it)."""
    import json as _json
    import shutil
    from pathlib import Path

    from pipeline.artifacts import Policy
    from pipeline.store import load_artifact
    from plugins.punch.shipped import FOLDER

    learn = Path(seed_folder) / "05_learn"
    policy = load_artifact(learn, Policy)
    assert isinstance(policy, Policy)
    target = Path(dest) if dest else load_robot(policy.robot).description.folder / FOLDER
    target.mkdir(parents=True, exist_ok=True)
    for name in ("meta.json", "arrays.npz"):
        shutil.copyfile(learn / name, target / name)
    row = _provenance(policy, command, _json.loads((learn / "meta.json").read_text())["plugin_version"])
    _write_shipped(target, row)
    return {"benchmark": "punch_ship", "folder": str(target), **row}


def ship_checkpoint(seed_folder: str, command: str, dest: str = "") -> dict[str, Any]:
    """Ship the policy of an unfinished seed: its last checkpoint.npz continued by the punch learner for no further
    episodes (``resume`` with ``episodes`` = the checkpoint's), so the artifact is what the learn stage would have
    written had the study stopped there (the best evaluated mean policy, ``keep_best``); ``provenance.json`` says
    at which episode it stopped. Same destination as :func:`ship`."""
    from pathlib import Path

    from pipeline.store import Provenance, save_artifact
    from plugins.punch.shipped import FOLDER

    folder = Path(seed_folder)
    ckpt = _last_checkpoint(folder)
    if ckpt is None:
        raise SystemExit(f"{folder}: no checkpoint of an unfinished learn stage (05_learn.checkpoint/checkpoint.npz)")
    with np.load(ckpt) as z:
        done = len(z["curve"])
    seed = int(folder.name.split("-")[1])
    ctx = StageContext(seed=seed, show_progress=False)
    policy = PunchLearner(PunchLearnerConfig(episodes=done, resume=str(ckpt), plot=False,
                                             checkpoint_every=0)).learn(None, ctx)
    target = Path(dest) if dest else ctx.robot.description.folder / FOLDER
    save_artifact(policy, target, Provenance("learn", PunchLearner.name, PunchLearner.version))
    row = _provenance(policy, command, PunchLearner.version, stopped_at_episode=done,
                      note="the study was stopped before this seed's last episode; its checkpoint, continued for 0 "
                           "episodes by the punch learner (resume)")
    _write_shipped(target, row)
    return {"benchmark": "punch_ship", "folder": str(target), **row}


def _learn_options(pairs: list[str]) -> dict[str, Any]:
    """``["stop_at_target=true", "pgpe.sigma=0.02"]`` → ``{"stop_at_target": True, "pgpe": {"sigma": 0.02}}``: the
    ``[learn]`` options of a seeds study, dotted keys into sub-tables, values as TOML reads them (else strings)."""
    import tomllib

    options: dict[str, Any] = {}
    for pair in pairs:
        key, text = pair.split("=", 1)
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        *tables, leaf = key.split(".")
        table = options
        for name in tables:
            table = table.setdefault(name, {})
        table[leaf] = value
    return options


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "learn":
        n = int(sys.argv[2]) if len(sys.argv) > 2 else 300
        out = learning(n, extras=sys.argv[3] if len(sys.argv) > 3 else "")
    elif len(sys.argv) > 1 and sys.argv[1] == "seeds":  # seeds N EPISODES OUT FIRST [key=value ...]
        args = [a for a in sys.argv[2:] if "=" not in a]
        out = seeds(int(args[0]) if len(args) > 0 else 5, int(args[1]) if len(args) > 1 else 1000,
                    args[2] if len(args) > 2 else "runs/punch-seeds", first_seed=int(args[3]) if len(args) > 3 else 0,
                    **_learn_options([a for a in sys.argv[2:] if "=" in a]))
    elif len(sys.argv) > 1 and sys.argv[1] == "progress":  # a running or stopped seeds study, from its checkpoints
        out = progress(sys.argv[2] if len(sys.argv) > 2 else "runs/punch-seeds")
    elif len(sys.argv) > 1 and sys.argv[1] in ("ship", "ship-checkpoint"):  # ship SEED_FOLDER "COMMAND" [DEST]
        how = ship if sys.argv[1] == "ship" else ship_checkpoint
        out = [how(sys.argv[2], sys.argv[3], sys.argv[4] if len(sys.argv) > 4 else "")]
    elif len(sys.argv) > 1 and sys.argv[1] == "replay":  # replay CHECKPOINT SEED [additive|log]
        out = replay(sys.argv[2], int(sys.argv[3]), "log" if sys.argv[4:5] == ["log"] else "additive")
    elif len(sys.argv) > 1 and sys.argv[1] == "quick":  # 0.5 ms only, ZMP loop (default) and filter
        out = [_episode(0.0005, repeat=3), _episode(0.0005, repeat=3, com_control="filter")]
    else:
        out = run()
    from pipeline.versions import results_line

    for r in out:
        print(results_line(r), flush=True)
