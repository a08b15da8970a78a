"""Ball punching (ch. 4.5) with the CoM redundancy resolved in a demonstration's feature space (ch. 5.5) vs the
weighted pseudo-inverse of eq. 4.14: a short learning run of each, one seed, the same hyper-parameters.

The feature space: the CMU karate clip 135_02 (first 600 frames), retargeted to HOAP-2 by ``riley``, PCA of the
joint angles by numpy SVD, the first M columns (M = 15 by default); the controller zeroes its right-arm rows.
M = 0 takes the pipeline's selected space instead (``pca`` + ``manipulability`` with task ``punch``: the held rule,
M = 12 without the arm on this clip; docs/feature-selection.md section 1c).

Figures per mode, of the deterministic (mean-action) policy after learning and of the run:

* ``momentum``: ball momentum [kg·m/s] of the mean policy; ``best_momentum``/``last10``: of the learning episodes.
* ``subspace_cos``: how much of the robot's non-right-arm joint displacement (from the start pose, all control
  steps of the mean-policy episode) lies in the demonstration's top-K principal directions of those joints,
  ``sqrt(Σ‖P_K d_t‖² / Σ‖d_t‖²)`` (1: only demonstrated directions; K = 3 by default).
* ``joint_corr``: Pearson correlation across the non-right-arm joints of the robot's RMS displacement with the
  demonstration's per-joint standard deviation (which joints move, and how much, relative to each other).
* ``span_residual``: the largest ‖d − W Wᵀ d‖ [rad] (0 up to joint-limit clipping in the feature mode).

Run ``python -m benchmarks.punch_space [episodes] [M] [posture_gain] [algorithm] [field=value ...]`` (default
100 15 0 pgpe; under a second an episode; ``field=value`` sets PunchLearnerConfig fields for both modes, e.g.
``env.com_control=filter pgpe.sigma=0.05``, the filter option; the defaults are the closed ZMP loop and σ = 0.01).
Both modes learn with the same algorithm and hyper-parameters.

``python -m benchmarks.punch_space select`` prints the punch selection per karate clip segment (each rule's M, the
held rule's numbers, the CoM's held reach against M; docs/feature-selection.md section 1c).

The seed study (issue #22 part 3): ``python -m benchmarks.punch_space seeds EPISODES M FIRST LAST OUT.jsonl
[POSTURE_GAIN [MODE,...]] [field=value ...]`` runs seeds FIRST..LAST, both modes each (or the MODEs named), and
appends one JSON line per run to OUT (:func:`seeds`): momentum, its ratio to the mode's own untrained punch
(``ratio_own``) and to the weighted pseudo-inverse's (``ratio_common``), the first periodic evaluation (every 50
episodes) at ×2.3 of each, the evaluations themselves and the likeness figures. ``python -m
benchmarks.punch_space table OUT.jsonl ...`` prints such rows as the markdown table of docs/punch.md.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses
import sys
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from benchmarks._cli import split_fields
from benchmarks._data import clip
from pipeline.artifacts import FeatureSpace, RobotTrajectory
from pipeline.config import build_options, nest_dotted
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.punch.controller import SpaceBasis, space_basis
from plugins.punch.env import PunchEnv
from plugins.punch.learner import PunchLearnerConfig, evaluate
from plugins.punch.punch_arm import punch_arm
from plugins.punch.training import LearnState, make_grid, train, train_pgpe

Vec = NDArray[np.float64]

CLIP = clip("cmu_135_02_karate_empi.c3d")


def retargeted(robot: Robot, frames: int = 600) -> RobotTrajectory:
    """The karate clip's first ``frames`` frames retargeted to ``robot`` by riley."""
    from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
    from plugins.riley import RileyConfig, RileyRetargeter

    motion = C3dIngester(C3dIngesterConfig()).ingest(CLIP, StageContext())
    motion = dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=robot.name))


def demonstration(robot: Robot, frames: int = 600) -> Vec:
    """(T, n) joint angles of the karate clip retargeted to ``robot`` (robot joint order)."""
    traj = retargeted(robot, frames)
    order = [traj.joint_names.index(j) for j in robot.joint_names]
    return np.asarray(traj.joint_pos[:, order], dtype=float)


def selected_space(robot: Robot, frames: int = 600) -> FeatureSpace:
    """The pipeline's own space for the punch: the ``pca`` plugin's basis of the clip, selected by
    ``manipulability`` with task ``punch`` at its defaults (the held rule; docs/feature-selection.md 1c)."""
    from plugins.features.extractors import PcaConfig, PcaExtractor
    from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig

    traj = retargeted(robot, frames)
    basis = PcaExtractor(PcaConfig(plot=False)).extract([traj], StageContext())
    return ManipulabilitySelector(ManipulabilitySelectorConfig(task="punch", plot=False)).select(
        basis, [traj], StageContext(robot_name=robot.name))


SEGMENTS = ((0, 600), (600, 1800), (1800, 3600), (3600, 5202), (0, 5202))
"""Karate clip frame ranges of :func:`selection`: the punches, the rest of the kata in three parts, and all of it."""


def selection(robot: Robot, segments: tuple[tuple[int, int], ...] = SEGMENTS) -> list[dict[str, Any]]:
    """Per clip segment: M of each rule for the punch task (the body rank once the arm is removed), the held rule's
    M_recon / M_held, the free directions kept, and the CoM's held reach over M (docs/feature-selection.md 1c)."""
    from pipeline.control.tasks import TASKS, punching_arm
    from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
    from plugins.features.extractors import PcaConfig, PcaExtractor
    from plugins.riley import RileyConfig, RileyRetargeter
    from plugins.select_manipulability import (
        ManipulabilitySelector,
        ManipulabilitySelectorConfig,
        sample_configurations,
    )
    from plugins.select_manipulability._held import held_curves, restrict_basis

    whole = C3dIngester(C3dIngesterConfig()).ingest(CLIP, StageContext())
    inside = np.array([j not in punching_arm(robot) for j in robot.joint_names])
    task = TASKS["punch"]
    rows = []
    for a, b in segments:
        motion = dataclasses.replace(whole, markers=whole.markers[a:b], valid=whole.valid[a:b])
        traj = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=robot.name))
        basis = PcaExtractor(PcaConfig(plot=False)).extract([traj], StageContext())
        row: dict[str, Any] = {"frames": [a, b]}
        rules: tuple[tuple[str, dict[str, Any]], ...] = (("held", {}), ("plateau", {"rule": "plateau"}),
                                                          ("threshold", {"rule": "threshold"}))
        for name, cfg in rules:
            space = ManipulabilitySelector(ManipulabilitySelectorConfig(task="punch", plot=False, **cfg)).select(
                basis, [traj], StageContext(robot_name=robot.name))
            row[f"{name}_dims"] = space.dims
            row[f"{name}_body_rank"] = space_basis(robot, space).basis.shape[1]
            if name == "held":
                row["rule"] = space.rule
        order = [basis.joint_names.index(j) for j in robot.joint_names]
        w, _ = restrict_basis(np.asarray(basis.components, dtype=float)[order], inside)
        qs = sample_configurations([traj], robot, 50)
        jac = [task.executed_state(robot, q).joint_jacobian for q in qs]
        labels = task.function(robot, qs[0]).labels
        held = np.array([not lab.startswith("com_") for lab in labels])
        dims = list(range(1, w.shape[1] + 1))
        reach, _, free, total = held_curves(jac, w, inside, dims, held)
        row.update({"free_total": total, "free_kept": free.tolist(),
                    "com_held_reach": np.round(reach[:, ~held], 3).tolist()})
        rows.append(row)
    return rows


def feature_space(robot: Robot, q: Vec, dims: int) -> FeatureSpace:
    """``pca_space`` of ``dims`` features, or with ``dims`` = 0 the selected space (:func:`selected_space`)."""
    return selected_space(robot, len(q)) if dims == 0 else pca_space(robot, q, dims)


def pca_space(robot: Robot, q: Vec, dims: int) -> FeatureSpace:
    """A FeatureSpace of the first ``dims`` principal directions of ``q`` (T, n), all joints."""
    mean = q.mean(axis=0)
    _, s, vt = np.linalg.svd(q - mean, full_matrices=False)
    recon = float(np.sqrt((s[dims:] ** 2).sum() / len(q)))
    return FeatureSpace(method="pca_svd", task="punch", joint_names=tuple(robot.joint_names), task_labels=("com",),
                        dims=dims, components=np.ascontiguousarray(vt[:dims].T), offset=mean,
                        candidate_dims=np.array([dims]), manipulability=np.zeros((1, 1)),
                        recon_error=np.array([recon]), rule=f"fixed M = {dims}")


def posture_figures(robot: Robot, env: PunchEnv, demo: Vec, k: int = 3,
                    space: SpaceBasis | None = None) -> dict[str, float]:
    """subspace_cos, joint_corr and span_residual of a recorded episode (module docstring)."""
    assert env.record is not None
    body = np.array([j not in punch_arm(robot).joints for j in robot.joint_names])
    d = np.array(env.record.targets)[:, body]
    d = d - d[0]
    demo_b = demo[:, body] - demo[:, body].mean(axis=0)
    _, _, vt = np.linalg.svd(demo_b, full_matrices=False)
    pk = vt[:k].T @ vt[:k]
    total = float((d**2).sum())
    cos = float(np.sqrt(((d @ pk) ** 2).sum() / total)) if total > 0 else float("nan")
    rms = np.sqrt((d**2).mean(axis=0))
    corr = float(np.corrcoef(rms, demo_b.std(axis=0))[0, 1])
    out = {"subspace_cos": cos, "joint_corr": corr, "joint_rms_max_rad": float(rms.max())}
    if space is not None:
        full = np.zeros((len(d), robot.n))
        full[:, body] = d
        out["span_residual_rad"] = space.residual(full)
    return out


def mode_row(robot: Robot, demo: Vec, fs: FeatureSpace, mode: str, seed: int, episodes: int,
             cfg: PunchLearnerConfig, algorithm: str = "pgpe", common_baseline: float | None = None) -> dict[str, Any]:
    """One learning run of ``mode`` ("weighted_pinv" or "feature_space") from ``seed``: the figures of the module
    docstring, the learning run's periodic evaluations, and ratios to the mode's own baseline and to
    ``common_baseline`` (the weighted pseudo-inverse's untrained punch; the mode's own when None)."""
    settings = cfg.env
    basis = space_basis(robot, fs) if mode == "feature_space" else None
    env = PunchEnv(robot, settings, basis)
    state = LearnState(np.zeros(make_grid().n_features), np.zeros(make_grid().n_features), [], [],
                       np.random.default_rng(seed))
    start = time.perf_counter()
    if algorithm == "pgpe":
        train_pgpe(env, cfg.pgpe, episodes, state, eval_every=50)
    else:
        train(env, cfg.actor_critic, episodes, state, eval_every=50)
    took = time.perf_counter() - start
    base_env, _ = evaluate(robot, settings, None, record=True, space=basis)
    final_env, final_ret = evaluate(robot, settings, state.theta, record=True, space=basis)
    com = np.array(final_env.record.com) if final_env.record else np.zeros((1, 3))
    ref = np.array(final_env.record.com_ref) if final_env.record else np.zeros((1, 3))
    own = base_env.ball_momentum
    common = own if common_baseline is None else common_baseline

    def first_at(baseline: float) -> float:  # nan when never, or when the baseline misses the ball (0)
        if not baseline > 0:
            return float("nan")
        return next((e for e, m, lost in state.evaluations if m >= 2.3 * baseline and not lost), float("nan"))

    return {
        "mode": mode, "seed": seed, "episodes": episodes, "algorithm": algorithm,
        "space_columns": 0 if basis is None else int(basis.basis.shape[1]),
        "baseline_momentum": own, "common_baseline_momentum": common,
        "momentum": final_env.ball_momentum,
        "ratio_own": final_env.ball_momentum / own if own > 0 else float("nan"),
        "ratio_common": final_env.ball_momentum / common if common > 0 else float("nan"),
        "return": final_ret,
        "best_momentum": float(max(state.momentum)),
        "episodes_to_x2.3": first_at(own),
        "episodes_to_x2.3_common": first_at(common),
        "last10_momentum": float(np.mean(state.momentum[-10:])),
        "fell_or_jumped": bool(final_env.fell or final_env.jumped),
        "com_x_travel_m": float(com[:, 0].max() - com[:, 0].min()),
        "com_tracking_max_m": float(np.abs(com - ref)[:, :2].max()),
        "seconds": took,
        "evaluations": [[e, m, bool(lost)] for e, m, lost in state.evaluations],
        **posture_figures(robot, final_env, demo, space=basis),
    }


MODES = ("weighted_pinv", "feature_space")
"""The two ways the CoM redundancy is resolved: eq. 4.14's weighted pseudo-inverse and the feature space."""


def _config(posture_gain: float, learner: dict[str, Any]) -> PunchLearnerConfig:
    return build_options(PunchLearnerConfig, nest_dotted({"env.control.space_posture_gain": posture_gain, **learner}),
                         "learn", "punch")


def run(episodes: int = 100, dims: int = 15, posture_gain: float = 0.0, seed: int = 0,
        algorithm: str = "pgpe", **learner: Any) -> dict[str, Any]:
    """Both modes with the same learner settings (``learner``: PunchLearnerConfig options as dotted keys, e.g.
    ``env.com_control``, ``pgpe.sigma``)."""
    robot = load_robot("hoap2")
    demo = demonstration(robot)
    fs = feature_space(robot, demo, dims)
    cfg = _config(posture_gain, learner)
    results: dict[str, Any] = {}
    for mode in ("weighted_pinv", "feature_space"):
        row = mode_row(robot, demo, fs, mode, seed, episodes, cfg, algorithm)
        results[mode] = {k: v for k, v in row.items() if isinstance(v, (int, float)) and k not in ("seed", "episodes")}
    return results


def seeds(episodes: int, dims: int, first: int, last: int, out: str, posture_gain: float = 0.0,
          modes: tuple[str, ...] = MODES, **learner: Any) -> list[dict[str, Any]]:
    """The 5-seed study (issue #22 part 3): seeds ``first..last``, each mode in turn, ``episodes`` of PGPE each;
    one JSON line per run appended to ``out`` as it finishes (so a stopped study keeps its rows). The common
    baseline is the weighted pseudo-inverse's untrained punch. ``modes``: a subset of :data:`MODES` (the weighted
    pseudo-inverse's rows do not depend on the space, so a second space needs only ``("feature_space",)``)."""
    from pipeline.versions import results_line

    robot = load_robot("hoap2")
    demo = demonstration(robot)
    fs = feature_space(robot, demo, dims)
    cfg = _config(posture_gain, learner)
    common = evaluate(robot, cfg.env, None, record=False)[0].ball_momentum
    rows = []
    for seed in range(first, last + 1):
        for mode in modes:
            row = {"study": "punch_space", "dims": dims, "posture_gain": posture_gain, "settings": learner,
                   **mode_row(robot, demo, fs, mode, seed, episodes, cfg, common_baseline=common)}
            rows.append(row)
            with open(out, "a") as fh:
                fh.write(results_line(row) + "\n")
            print(f"seed {seed} {mode}: x{row['ratio_own']:.2f} own, x{row['ratio_common']:.2f} common, "
                  f"{row['momentum']:.4f} kg m/s, to x2.3 {row['episodes_to_x2.3']}, "
                  f"corr {row['joint_corr']:.2f}, top-3 {row['subspace_cos']:.2f}, {row['seconds']:.0f} s", flush=True)
    return rows


def table(paths: list[str]) -> str:
    """A markdown table of seed-study rows (``seeds``' JSON lines in ``paths``): per space and mode, each seed's
    momentum and ratios, then the mean ± std over the seeds."""
    import json
    import warnings
    from pathlib import Path

    warnings.filterwarnings("ignore", category=RuntimeWarning)  # nanmean of a mode whose baseline is 0 everywhere
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["mode"], int(r["space_columns"])), []).append(r)
    out = ["| mode (space columns) | seed | baseline | momentum | × own | × common | to ×2.3 | joint corr. | top-3 |",
           "|---|---|---|---|---|---|---|---|---|"]

    def cell(r: dict[str, Any]) -> list[str]:
        reach = r["episodes_to_x2.3"] if r["baseline_momentum"] > 0 else float("nan")  # rows before the fix
        own = "— (baseline 0)" if r["ratio_own"] != r["ratio_own"] else f"×{r['ratio_own']:.2f}"
        return [f"{r['baseline_momentum']:.4f}", f"{r['momentum']:.4f}", own,
                f"×{r['ratio_common']:.2f}", "—" if reach != reach else str(int(reach)), f"{r['joint_corr']:.2f}",
                f"{r['subspace_cos']:.2f}"]

    for (mode, cols), rs in groups.items():
        name = mode if cols == 0 else f"{mode} ({cols})"
        for r in sorted(rs, key=lambda r: r["seed"]):
            out.append(f"| {name} | {r['seed']} | " + " | ".join(cell(r)) + " |")
        keys = ("baseline_momentum", "momentum", "ratio_own", "ratio_common", "joint_corr", "subspace_cos")
        stats = {k: (float(np.nanmean([r[k] for r in rs])), float(np.nanstd([r[k] for r in rs]))) for k in keys}
        reached = sum(r["episodes_to_x2.3"] == r["episodes_to_x2.3"] and r["baseline_momentum"] > 0 for r in rs)
        out.append(f"| {name} | mean ± std of {len(rs)} | {stats['baseline_momentum'][0]:.4f} | "
                   f"{stats['momentum'][0]:.4f} ± {stats['momentum'][1]:.4f} | ×{stats['ratio_own'][0]:.2f} | "
                   f"×{stats['ratio_common'][0]:.2f} | {reached} of {len(rs)} | {stats['joint_corr'][0]:.2f} | "
                   f"{stats['subspace_cos'][0]:.2f} |")
    return "\n".join(out)


def main(argv: list[str]) -> None:
    argv, learner = split_fields(argv, strings=("env.com_control",))
    if argv and argv[0] == "select":  # the punch selection per clip segment, one JSON line each
        from pipeline.versions import results_line

        for row in selection(load_robot("hoap2")):
            print(results_line(row), flush=True)
        return
    if argv and argv[0] == "table":  # table ROWS.jsonl ...: the seed study as a markdown table
        print(table(argv[1:]))
        return
    if argv and argv[0] == "seeds":  # seeds EPISODES M FIRST LAST OUT.jsonl [POSTURE_GAIN [MODE,...]] [field=value]
        seeds(int(argv[1]), int(argv[2]), int(argv[3]), int(argv[4]), argv[5],
              float(argv[6]) if len(argv) > 6 else 0.0, tuple(argv[7].split(",")) if len(argv) > 7 else MODES,
              **learner)
        return
    episodes = int(argv[0]) if argv else 100
    dims = int(argv[1]) if len(argv) > 1 else 15
    gain = float(argv[2]) if len(argv) > 2 else 0.0
    algorithm = argv[3] if len(argv) > 3 else "pgpe"
    res = run(episodes, dims, gain, algorithm=algorithm, **learner)
    print(f"punch, {episodes} episodes of {algorithm}, seed 0, feature space M = {dims}, posture gain {gain}"
          + (f", {learner}" if learner else ""))
    keys = list(dict.fromkeys(k for r in res.values() for k in r))
    print(f"{'':22s}" + "".join(f"{m:>16s}" for m in res))
    for k in keys:
        print(f"{k:22s}" + "".join(f"{float(res[m].get(k, float('nan'))):16.4g}" for m in res))


if __name__ == "__main__":
    main(sys.argv[1:])
