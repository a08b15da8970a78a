"""Which feature space moves the arms as the human does at xi = 0 (issue #25 with #22 part 4; dissertation sec. 5.4).

The dissertation: in its 18-dimensional PCA space the squat "does use arms and other joints as in the human's
demonstration", where the minimum-norm squat does not. At xi = 0 (eq. 5.7 alone) a feature space can only drive
the arms if it couples them to the legs: a space holding arm-only directions leaves them in the task's null space,
which eq. 5.7 leaves at the minimum norm. Measured on the shared squat (``python -m benchmarks.selection sweep``,
docs/feature-selection.md section 4):

* HOAP-2: the dissertation's criterion as read by the plateau rule takes all 21 features (joint space, arms 0.08 of
  the human's range); its printed M = 18 (bare, as it runs it) moves them through 0.29; only the smallest spaces
  that still control all 12 task variables (M = M_rank = 12..14) move them as the human does (0.66-0.73; the
  human's own depth-following arm motion 0.69), and at M = 12 the whole joint pattern is the human's more than the
  minimum norm's (likeness 0.811 vs 0.690, upper body 0.567 vs 0.302). The selector's completion (on by default)
  adds back joint space there (M = 12 + 8 = 20: arms 0.10).
* G1: its PCA has 23 features (the clip moves 23 of its 29 joints), the last two the leg directions that hold the
  soles. No bare space from M = 12 to 21 squats cleanly (they lack those; at the dissertation's 18 it falls, and
  adding the two to W_M does not save M = 12, 15, 18 or 20); completed, and at the default M = 23 (every moved
  joint), it is the minimum-norm squat (arms 0.29). M = 22, one leg direction short of the moved joints, squats
  bare with the arms through the human's share (0.64; the human 0.65) and a likelier joint pattern (0.791 vs
  0.527).

So the defaults stay (plateau + completion, xi = 0); the pull (``xi_gain = 5``) is what moves the arms on both.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipeline.artifacts import FeatureSpace, RobotTrajectory
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from plugins.features.extractors import PcaConfig, PcaExtractor
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.trc_ingest import TrcIngester

from ..conftest import clip
from .test_select_manipulability import DISSERTATION_M, retargeted_squat, select

GROUPS = ("legs", "waist", "arms")


def _row(name: str, s: dict) -> str:
    return (f"\n{name} (M = {s['dims']}): " + ", ".join(f"{g} {s[f'rom_{g}_ratio']:.2f}" for g in GROUPS)
            + f" of the human's range; likeness {s['demonstration_correlation']:.3f} (upper body "
              f"{s['demonstration_correlation_upper_body']:.3f}); CoM {s['com_lowering_pct']:.1f} %, feet "
              f"{s['feet_moved_mm']:.2f} mm, fell {s['fell']}, posture back within "
              f"{s['posture_return_rms_rad']:.3f} rad")


def _squat(space: FeatureSpace, folder: Path, robot: str = "hoap2", **cfg) -> dict:
    ctx = StageContext(robot_name=robot, show_progress=False)
    return SquatExecutor(SquatExecutorConfig(plot=False, demonstration=str(folder), **cfg)).execute(
        space, ctx).summary_stats


@pytest.fixture(scope="module")
def hoap2(tmp_path_factory) -> dict[str, dict]:
    """The xi = 0 squats on HOAP-2: minimum norm, M_rank bare and completed, the dissertation's M bare."""
    folder = tmp_path_factory.mktemp("squat_arms") / "02_retarget"
    save_artifact(retargeted_squat(), folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
    m_rank = int(re.search(r"M_rank = (\d+) ", select(complete=False).rule)[1])
    spaces = {"rank": select(rule="fixed", fixed_dims=m_rank, complete=False),
              "rank completed": select(rule="fixed", fixed_dims=m_rank),
              "dissertation": select(rule="fixed", fixed_dims=DISSERTATION_M, complete=False)}
    out = {"minimum norm": _squat(select(), folder, mode="joint")}
    out |= {name: _squat(space, folder) for name, space in spaces.items()}
    for name, s in out.items():
        print(_row(f"HOAP-2 {name}", s))
    return out


def test_the_smallest_space_that_controls_the_task_moves_the_arms_as_the_human_does(hoap2):
    """M = M_rank (12: J_f of full row rank on every frame), bare: the arms through about the human's own
    depth-following share of its range (measured 0.66; the human 0.69), the legs as the human's, CoM lowered, the
    feet put, and the whole joint pattern likelier to the human's than the minimum norm's (0.811 vs 0.690)."""
    s, mn = hoap2["rank"], hoap2["minimum norm"]
    assert s["dims"] == 12 and s["null_space"] == "none (xi = 0)"
    assert s["com_lowering_pct"] >= 25.0 and not s["fell"] and s["feet_moved_mm"] < 2.0  # measured 30.0 %, 0.31 mm
    assert s["rom_arms_ratio"] > 0.5 > 0.15 > mn["rom_arms_ratio"]  # measured 0.66 and 0.08
    assert s["rom_legs_ratio"] > 0.8  # measured 1.10
    assert s["demonstration_correlation"] > mn["demonstration_correlation"] + 0.05  # measured 0.811 vs 0.690
    assert s["demonstration_correlation_upper_body"] > mn["demonstration_correlation_upper_body"] + 0.1  # 0.567, 0.302
    assert s["posture_return_rms_rad"] < 0.05 < mn["posture_return_rms_rad"]  # measured 0.008 and 0.228 rad


def test_neither_the_printed_m_nor_the_completed_space_does(hoap2):
    """The dissertation's M = 18 moves the arms, but through under half of what the human does (measured 0.29);
    the selector's completion turns M_rank's space back into (nearly) joint space, whose squat keeps them still."""
    fs, done, mn = hoap2["dissertation"], hoap2["rank completed"], hoap2["minimum norm"]
    assert fs["dims"] == DISSERTATION_M and not fs["fell"] and 0.15 < fs["rom_arms_ratio"] < 0.5
    assert done["dims"] > 18 and done["rom_arms_ratio"] < 0.2  # measured M = 12 + 8, arms 0.10
    assert abs(done["demonstration_correlation"] - mn["demonstration_correlation"]) < 0.05  # 0.699 vs 0.690


@pytest.fixture(scope="module")
def g1(tmp_path_factory) -> dict[str, dict]:
    """The xi = 0 squats on G1 (``xi_gain = 0``: its robot.toml's default pull, 5, off)."""
    ctx = StageContext(robot_name="g1", show_progress=False)
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(clip("addbiomech_subject4_squats1.trc"), ctx)
    demo: RobotTrajectory = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, ctx)
    folder = tmp_path_factory.mktemp("squat_arms_g1") / "02_retarget"
    save_artifact(demo, folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
    basis = PcaExtractor(PcaConfig(plot=False)).extract([demo], ctx)

    def space(**cfg) -> FeatureSpace:
        return ManipulabilitySelector(ManipulabilitySelectorConfig(plot=False, **cfg)).select(basis, [demo], ctx)

    features = basis.components.shape[1]  # 23: the data's rank
    out = {name: _squat(space(rule="fixed", fixed_dims=m, complete=complete), folder, "g1", xi_gain=0.0)
           for name, m, complete in (("rank", 12, False), ("dissertation", DISSERTATION_M, False),
                                     ("dissertation completed", DISSERTATION_M, True),
                                     ("one short", features - 1, False))}
    for name, s in out.items():
        print(_row(f"G1 {name}", s))
    return out


def test_on_g1_no_bare_space_squats_and_the_completed_one_keeps_the_arms_still(g1):
    """G1's PCA lacks the leg directions holding the soles needs: the bare spaces lose the CoM plan and the feet
    (M = 12: CoM plan error 87 mm, feet 89 mm; M = 18 falls), and completed (M = 18 + 5) the squat is the
    minimum-norm one (arms 0.29)."""
    for name in ("rank", "dissertation"):
        s = g1[name]
        assert s["fell"] or s["feet_moved_mm"] > 10.0 or s["com_lowering_pct"] < 25.0, name
        assert s["plan_com_error_max_mm"] > 10.0, name  # measured 87 and 71 mm (completed: 0.15)
    done = g1["dissertation completed"]
    assert done["dims"] == 23 and not done["fell"] and done["com_lowering_pct"] >= 25.0
    assert done["feet_moved_mm"] < 2.0 and done["rom_arms_ratio"] < 0.4  # measured 1.18 mm, 0.29


def test_on_g1_the_space_one_leg_direction_short_of_the_moved_joints_squats_and_moves_the_arms(g1):
    """M = 22 of the 23 features, bare: every direction the clip moves but the last (a leg direction, spread 1.1e-4
    rad): no fall, CoM lowered 30.1 %, feet 1.19 mm, plan CoM error 0.06 mm, arms 0.64 of the human's range (its own
    depth-following share 0.65), likeness 0.791 (upper body 0.507) against the minimum norm's 0.527 (-0.565);
    the posture comes back less well (0.60 rad RMS off at the end against 0.30; not asserted). The last two
    features' spreads are within 10 % of each other (1.2e-4 and 1.1e-4 rad), so which leg direction is left out
    follows small changes of the retarget: this is a finding on today's retarget, not a default."""
    s, done = g1["one short"], g1["dissertation completed"]
    assert s["dims"] == 22 and s["null_space"] == "none (xi = 0)"
    assert not s["fell"] and s["com_lowering_pct"] >= 25.0 and s["returned_to_start"]
    assert s["feet_moved_mm"] < 2.0 and s["plan_com_error_max_mm"] < 1.0
    assert s["rom_arms_ratio"] > 0.5 > 0.4 > done["rom_arms_ratio"]
    assert s["demonstration_correlation"] > done["demonstration_correlation"] + 0.1
