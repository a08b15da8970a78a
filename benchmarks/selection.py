"""Chapter 5's choices on the shared squat (issue #22 part 4): M by each selection rule, centred vs uncentred PCA,
and the range of motion per joint group of the feature-space and minimum-norm squats against the human's.

The demonstration is ``data/addbiomech_subject4_squats1.trc`` ingested by ``trc`` and retargeted to HOAP-2 by
``riley`` (default settings); the basis is the ``pca`` plugin's (``center`` true, and false for the dissertation's
uncentred ``C_q``); the selector is ``manipulability`` (task squat, 50 frames) with ``rule`` plateau (default),
threshold and fixed (M = 18). Rows (JSON lines, :func:`pipeline.versions.results_line`):

* ``selection``: per basis and rule, M, the reconstruction error there, and the rule text;
* ``squat``: per squat (minimum norm; feature space of each rule's M at xi = 0, and at xi_gain = 5 with the
  ``pull`` argument), the range of motion [rad] of each joint group, its ratio to the demonstration's, the
  likeness (Pearson's r of the depth profiles, all joints and upper body), CoM lowering and whether it fell.

Run ``python -m benchmarks.selection [pull]`` (about 1 min on one core; ``pull`` adds the xi_gain = 5 squats).

``python -m benchmarks.selection sweep [tail] [ROBOT ...]`` (default hoap2 g1; about 2-5 min per robot on one core;
issue #25: which M moves the arms at xi = 0) retargets the shared squat to each robot and writes, per robot:

* ``curves``: per candidate M, the worst task variable's reach (Fig. 5.5's quantity, mean over the sampled frames)
  as a fraction of its full-basis value, the largest gain of feature M (the plateau rule's g_i(M)) and its
  variable, the feature's spread in the demonstration [rad], the reconstruction error and the smallest rank of J_f,
  and what each rule picks (plateau, threshold, with and without completion);
* ``m_sweep``: the xi = 0 squat (the executor's defaults) in the first M features for each M from the smallest with
  J_f of full row rank to all of them, as the rule's W_M alone (``complete = false``, as the dissertation runs its
  18) and completed, beside the minimum-norm squat: CoM lowering, fall, feet, ZMP margin, plan CoM error, the
  range of motion of legs, waist and arms over the human's, likeness (all joints, upper body) and whether the
  posture comes back. The basis has the data's rank of features (the automatic M of the ``pca`` plugin: 21 on
  HOAP-2, 23 on G1, whose retarget leaves its six wrist joints still);
* ``m_sweep_tail`` (with ``tail``): the same squat, bare, in W_M plus the basis's last two features, for M from
  M_rank to all but three: whether the directions the demonstration uses least (on G1 the two leg directions a cap
  at 21 features left out) are what the smaller bare spaces lack.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pipeline.artifacts import FeatureBasis, FeatureSpace, RobotTrajectory
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from pipeline.versions import results_line

SQUAT = Path(__file__).resolve().parents[1] / "data" / "addbiomech_subject4_squats1.trc"
RULES = ("plateau", "threshold", "fixed")
GROUPS = ("legs", "waist", "arms")


def _ctx(robot: str) -> StageContext:
    return StageContext(robot_name=robot, show_progress=False)


def demonstration(robot: str = "hoap2") -> RobotTrajectory:
    """The shared squat retargeted to ``robot`` (as tests/plugins/test_select_manipulability.py does for HOAP-2)."""
    from plugins.riley import RileyConfig, RileyRetargeter
    from plugins.trc_ingest import TrcIngester

    motion = TrcIngester(TrcIngester.Config(plot=False)).read(SQUAT, _ctx(robot))
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, _ctx(robot))


def basis(demo: RobotTrajectory, center: bool) -> FeatureBasis:
    from plugins.features.extractors import PcaConfig, PcaExtractor

    return PcaExtractor(PcaConfig(plot=False, center=center)).extract([demo], _ctx(demo.robot))


def space(b: FeatureBasis, demo: RobotTrajectory, rule: str, **cfg: Any) -> FeatureSpace:
    from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig

    config = ManipulabilitySelectorConfig(rule=rule, plot=False, **cfg)  # type: ignore[arg-type]
    return ManipulabilitySelector(config).select(b, [demo], _ctx(demo.robot))


def squat_row(item: FeatureSpace, folder: Path, label: str, robot: str = "hoap2", **cfg: Any) -> dict[str, Any]:
    from plugins.squat import SquatExecutor, SquatExecutorConfig

    cfg = {"xi_gain": 0.0, **cfg}  # the feature space alone (the executor's default) unless a row asks for the pull
    rollout = SquatExecutor(SquatExecutorConfig(plot=False, demonstration=str(folder), **cfg)).execute(
        item, _ctx(robot))
    s = rollout.summary_stats
    row: dict[str, Any] = {"benchmark": "selection", "figure": "squat", "robot": robot, "squat": label,
                           "mode": s["mode"], "dims": s["dims"], "xi_gain": cfg.get("xi_gain", 0.0)}
    for g in GROUPS:
        row |= {f"rom_{g}_rad": s[f"rom_{g}_rad"], f"rom_{g}_demo_rad": s[f"rom_{g}_demo_rad"],
                f"rom_{g}_ratio": s[f"rom_{g}_ratio"]}
    return row | {"likeness": s["demonstration_correlation"],
                  "likeness_upper_body": s["demonstration_correlation_upper_body"],
                  "com_lowering_pct": s["com_lowering_pct"], "fell": s["fell"],
                  "feet_moved_mm": s["feet_moved_mm"], "min_zmp_margin_mm": s["min_zmp_margin_mm"],
                  "plan_com_error_max_mm": s["plan_com_error_max_mm"], "returned_to_start": s["returned_to_start"],
                  "posture_return_rms_rad": s["posture_return_rms_rad"]}


def run(pull: bool = False) -> Iterator[dict[str, Any]]:
    demo = demonstration()
    spaces: dict[str, FeatureSpace] = {}
    for center in (True, False):
        b = basis(demo, center)
        for rule in RULES:
            sp = space(b, demo, rule)
            if center:
                spaces[rule] = sp
            yield {"benchmark": "selection", "figure": "selection", "center": center, "rule": rule, "dims": sp.dims,
                   "recon_error_rad": float(sp.recon_error[sp.dims - 1]), "recon_error_m1_rad": float(b.recon_error[0]),
                   "dissertation_dims": 18, "text": sp.rule}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "02_retarget"
        save_artifact(demo, folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
        yield squat_row(spaces["plateau"], folder, "minimum norm", mode="joint")
        for rule in RULES:
            yield squat_row(spaces[rule], folder, f"feature space ({rule})")
            if pull:
                yield squat_row(spaces[rule], folder, f"feature space ({rule}), pull", xi_gain=5.0, xi_target="mean")


def curves(demo: RobotTrajectory, b: FeatureBasis) -> dict[str, Any]:
    """The ``curves`` row of ``demo``'s robot (module docstring), from the selector's own FeatureSpace numbers."""
    import numpy as np

    from plugins.select_manipulability._rules import feature_gains

    bare = space(b, demo, "plateau", complete=False)
    mean = np.asarray(bare.manipulability)
    worst = (mean / np.maximum(mean[-1], 1e-300)).min(axis=1)
    gains = feature_gains(mean)
    names = list(b.joint_names)
    std = (demo.joint_pos[:, [names.index(j) for j in bare.joint_names]] - bare.offset) @ bare.components
    picks = {f"{rule}_{'completed' if complete else 'bare'}": space(b, demo, rule, complete=complete).dims
             for rule in ("plateau", "threshold") for complete in (False, True)}
    return {"benchmark": "selection", "figure": "curves", "robot": demo.robot, "joints": len(names),
            "features": int(b.components.shape[1]), "dims": [int(m) for m in bare.candidate_dims],
            "worst_reach_fraction": worst.round(4).tolist(), "max_gain": gains.max(axis=1).round(4).tolist(),
            "max_gain_variable": [bare.task_labels[int(i)] for i in gains.argmax(axis=1)],
            "feature_std_rad": np.std(std, axis=0).round(5).tolist(),
            "recon_error_rad": np.asarray(bare.recon_error).round(5).tolist(), "rule_text": bare.rule, **picks}


def with_last_two(b: FeatureBasis, demo: RobotTrajectory, m: int) -> FeatureSpace:
    """The bare space of the first ``m`` features of ``b`` and its last two (rule fixed, no completion)."""
    import dataclasses

    import numpy as np

    from plugins.features._frames import projection_errors

    r = b.components.shape[1]
    W = b.components[:, [*range(m), r - 2, r - 1]]
    tail = dataclasses.replace(b, components=W, recon_error=projection_errors(demo.joint_pos, b.offset, W))
    return space(tail, demo, "fixed", fixed_dims=int(np.shape(W)[1]), complete=False)


def sweep(robots: tuple[str, ...] = ("hoap2", "g1"), tail: bool = False) -> Iterator[dict[str, Any]]:
    """Per robot, the ``curves`` row, then the minimum-norm squat and the xi = 0 squat in W_M (bare and completed)
    for M from the smallest full-rank one (M_rank) to all features, and with ``tail`` the bare W_M plus the last
    two features (module docstring)."""
    for robot in robots:
        demo = demonstration(robot)
        b = basis(demo, True)
        row = curves(demo, b)
        yield row
        m_rank = int(re.search(r"M_rank = (\d+) ", row["rule_text"])[1])  # type: ignore[index]
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / "02_retarget"
            save_artifact(demo, folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
            yield squat_row(space(b, demo, "plateau"), folder, "minimum norm", robot, mode="joint")
            for m in range(m_rank, row["features"] + 1):
                for complete in (False, True):
                    item = space(b, demo, "fixed", fixed_dims=m, complete=complete)
                    yield {**squat_row(item, folder, f"M = {m} {'completed' if complete else 'bare'}", robot),
                           "figure": "m_sweep", "rule_dims": m, "completed": complete}
            for m in range(m_rank, row["features"] - 2) if tail else ():
                r = row["features"]
                yield {**squat_row(with_last_two(b, demo, m), folder, f"M = {m} + features {r - 1}, {r}", robot),
                       "figure": "m_sweep_tail", "rule_dims": m, "completed": False}


if __name__ == "__main__":
    args = sys.argv[1:]
    robots = tuple(a for a in args[1:] if a != "tail") or ("hoap2", "g1")
    rows = sweep(robots, tail="tail" in args[1:]) if args[:1] == ["sweep"] else run(pull="pull" in args)
    for r in rows:
        print(results_line(r), flush=True)
