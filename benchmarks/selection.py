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
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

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


def demonstration() -> RobotTrajectory:
    """The shared squat retargeted to HOAP-2 (as tests/plugins/test_select_manipulability.py does)."""
    from plugins.riley import RileyConfig, RileyRetargeter
    from plugins.trc_ingest import TrcIngester

    motion = TrcIngester(TrcIngester.Config(plot=False)).read(SQUAT, StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext())


def basis(demo: RobotTrajectory, center: bool) -> FeatureBasis:
    from plugins.features.extractors import PcaConfig, PcaExtractor

    return PcaExtractor(PcaConfig(plot=False, center=center)).extract([demo], StageContext())


def space(b: FeatureBasis, demo: RobotTrajectory, rule: str) -> FeatureSpace:
    from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig

    cfg = ManipulabilitySelectorConfig(rule=rule, plot=False)  # type: ignore[arg-type]
    return ManipulabilitySelector(cfg).select(b, [demo], StageContext())


def squat_row(item: FeatureSpace, folder: Path, label: str, **cfg: Any) -> dict[str, Any]:
    from plugins.squat import SquatExecutor, SquatExecutorConfig

    cfg = {"xi_gain": 0.0, **cfg}  # the feature space alone (the executor's default) unless a row asks for the pull
    rollout = SquatExecutor(SquatExecutorConfig(plot=False, demonstration=str(folder), **cfg)).execute(
        item, StageContext())
    s = rollout.summary_stats
    row: dict[str, Any] = {"benchmark": "selection", "figure": "squat", "squat": label, "mode": s["mode"],
                           "dims": s["dims"], "xi_gain": cfg.get("xi_gain", 0.0)}
    for g in GROUPS:
        row |= {f"rom_{g}_rad": s[f"rom_{g}_rad"], f"rom_{g}_demo_rad": s[f"rom_{g}_demo_rad"],
                f"rom_{g}_ratio": s[f"rom_{g}_ratio"]}
    return row | {"likeness": s["demonstration_correlation"],
                  "likeness_upper_body": s["demonstration_correlation_upper_body"],
                  "com_lowering_pct": s["com_lowering_pct"], "fell": s["fell"]}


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


if __name__ == "__main__":
    for r in run(pull="pull" in sys.argv[1:]):
        print(results_line(r), flush=True)
