"""The selection rules of ch. 5 (issue #22 part 4) on the shared squat, and the uncentred PCA of eq. 5.2-5.3.

The default ``plateau`` rule reads Fig. 5.5 as the dissertation does ("the manipulability in some direction starts
to decrease around dimension 17 ... we selected 18"): M is the last feature that still makes some task variable's
reachable velocity grow by more than 5 % of its full value, but no fewer than the reconstruction error and the rank
need. On the shared AddBiomechanics squat the last principal direction (variance 1e-7 rad^2) still adds 28 % of the
soles' pitch reach and 20 % of the CoM's fore-aft reach, so the rule takes all 21 features, not 18: the
retargeted squat keeps the leg pitch joints in nearly fixed proportions (soles flat), and the direction it never
uses is the one that pitches the soles and moves the CoM forward. The threshold rule (>= 0.65 of the M = 21 reach)
stops below the dissertation's 18 because it accepts that 35 % loss.
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis
from pipeline.control.tasks import TASKS
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.features.extractors import PcaConfig, PcaExtractor
from plugins.select_manipulability import sample_configurations
from plugins.select_manipulability._rules import feature_gains, plateau_dims, plateau_rule

from .test_select_manipulability import DISSERTATION_M, retargeted_squat, select

SHARED_SQUAT_PLATEAU_M = 21


@functools.lru_cache(maxsize=2)
def pca(center: bool) -> FeatureBasis:
    """The pca plugin's basis of the retargeted shared squat, centred (default) or the dissertation's uncentred."""
    return PcaExtractor(PcaConfig(plot=False, center=center)).extract([retargeted_squat()], StageContext())


@functools.lru_cache(maxsize=8)
def chosen(rule: str, center: bool = True):
    return select(pca(center), rule=rule, complete=False)  # the rule's W_M (completion: test_select_completion.py)


def _row_norm_curves(basis: FeatureBasis, frames: int = 50) -> np.ndarray:
    """(21, 12) mean over frames of ‖row_i(J W_M)‖, computed row by row (not through the SVD of J_f)."""
    robot = load_robot("hoap2")
    order = [basis.joint_names.index(j) for j in robot.joint_names]
    w = basis.components[order]
    qs = sample_configurations([retargeted_squat()], robot, frames)
    out = np.zeros((w.shape[1], 12))
    for q in qs:
        jac = TASKS["squat"].function(robot, q).joint_jacobian
        contrib = (jac @ w) ** 2  # (12, M): what each feature adds to each row's squared reach
        out += np.sqrt(np.cumsum(contrib, axis=1)).T
    return out / len(qs)


def test_the_default_rule_on_the_shared_squat_takes_every_feature():
    space = chosen("plateau")
    assert select().dims == space.dims  # plateau is the default
    print(f"\nplateau rule: M = {space.dims} (dissertation {DISSERTATION_M})\n{space.rule}")
    assert space.dims == SHARED_SQUAT_PLATEAU_M and space.rule.startswith("plateau rule (dissertation sec. 5.4)")
    # measured since riley's d4864eb: feature 21 adds 0.267 of the soles' pitch reach (0.276 since the marker sets'
    # format 2, 0.281 before), M_recon = 9 (10 before d4864eb); the figures move with the retarget, the M does not
    plateau_gain = float(re.search(r"M_plateau = 21 \(it adds ([0-9.]+) in right_foot_pitch\)", space.rule)[1])
    assert 0.2 < plateau_gain < 0.35
    m_recon = int(re.search(r"M_recon = (\d+) ", space.rule)[1])
    assert m_recon < DISSERTATION_M and "M_rank = 12 " in space.rule  # the reconstruction error does not bind
    assert f"the dissertation chose M = {DISSERTATION_M} for this task" in space.rule
    # independently: the curves from the rows of J W_M, and the last feature's gain in each direction
    curves = _row_norm_curves(pca(True))
    assert np.allclose(curves, space.manipulability, rtol=1e-9)
    gain = curves[-1] / curves[-1] - curves[-2] / curves[-1]
    labels = space.task_labels
    assert gain[labels.index("right_foot_pitch")] > 0.25 and gain[labels.index("com_from_right_foot_x")] > 0.15
    # the dissertation's M = 18 gives up that much of the sole pitch and fore-aft CoM reach
    at18 = curves[DISSERTATION_M - 1] / curves[-1]
    assert at18[labels.index("right_foot_pitch")] < 0.75 and at18[labels.index("com_from_right_foot_x")] < 0.8
    # and a rule that stops at 18 ignores later features that each add over a fifth of some direction's reach
    # (measured since riley's d4864eb: feature 18 adds 0.295, 19-21 at most 0.267, so a growth tolerance of
    # 0.27..0.29 gives M = 18; before it, feature 19 added 0.314 > feature 18's 0.305 and no tolerance gave 18)
    gains = feature_gains(space.manipulability).max(axis=1)
    assert gains[DISSERTATION_M:].max() > 0.2


def test_the_threshold_rule_stays_below_the_dissertations_m():
    threshold, plateau = chosen("threshold"), chosen("plateau")
    print(f"\nthreshold rule: M = {threshold.dims}; plateau rule: M = {plateau.dims}")
    assert threshold.dims < DISSERTATION_M < plateau.dims
    assert threshold.rule.startswith("threshold rule: smallest M in 1..21")


def test_the_plateau_is_robust_to_the_tolerance_and_the_sampled_frames():
    for tol in (0.02, 0.1, 0.2):
        assert select(pca(True), growth_tolerance=tol).dims == SHARED_SQUAT_PLATEAU_M
    assert select(pca(True), frames=120).dims == SHARED_SQUAT_PLATEAU_M
    assert select(pca(True), directions=("com_*",)).dims == SHARED_SQUAT_PLATEAU_M  # the CoM rows alone too


def test_fixed_rule_takes_the_dissertations_m():
    space = chosen("fixed")
    assert space.dims == DISSERTATION_M and space.components.shape == (21, DISSERTATION_M)
    assert space.rule.startswith(f"fixed rule: M = {DISSERTATION_M} as configured (reconstruction error ")
    # measured 0.00034 rad since riley's d4864eb (0.0005 before): well below the plateau rule's 0.01 rad
    assert float(re.search(r"reconstruction error ([0-9.e-]+) rad", space.rule)[1]) < 0.002


def test_plateau_semantics_on_made_up_curves():
    dims = np.arange(1, 9)
    mean = np.ones((8, 2)) * np.array([[1, 2]])
    mean[:5] *= np.linspace(0.2, 1.0, 5)[:, None]  # the curves grow by 0.2 of their final value up to M = 5
    assert feature_gains(mean)[4].tolist() == pytest.approx([0.2, 0.2]) and np.all(feature_gains(mean)[5:] == 0)
    both = np.ones(2, dtype=bool)
    assert plateau_dims(mean, both, 0.05) == (5, 0, pytest.approx(0.2))
    assert plateau_dims(mean, both, 0.25)[0] == 1  # nothing grows by more than 25 %: the curves are flat
    recon = np.linspace(0.08, 0.0, 8)
    full = np.full(8, 2, dtype=np.int64)
    m, text = plateau_rule(dims, mean, recon, full, 2, both, ("a", "b"), 0.05, 0.01)
    assert m == 8 and "M_plateau = 5 " in text and "M_recon = 8 " in text  # the reconstruction error binds
    rank = np.array([0, 1, 1, 1, 1, 1, 2, 2], dtype=np.int64)
    m, text = plateau_rule(dims, mean, np.zeros(8), rank, 2, both, ("a", "b"), 0.05, 0.01)
    assert m == 7 and "M_rank = 7 " in text and "later features add at most 0.000" in text


def test_uncentred_pca_is_the_dissertations_c_q():
    basis = pca(False)
    q = retargeted_squat().joint_pos
    c_q = q.T @ q / len(q)
    eig, vec = np.linalg.eigh(c_q)
    eig, vec = eig[::-1], vec[:, ::-1]
    w = basis.components
    assert np.all(basis.offset == 0.0) and basis.preprocessing["centered"] is False
    assert np.allclose(np.abs(w.T @ vec), np.eye(21), atol=1e-6)  # the eigenvectors of C_q, largest first
    recon = np.sqrt(np.maximum(np.trace(c_q) - np.cumsum(eig), 0.0) / 21)
    assert np.allclose(basis.recon_error, recon, atol=1e-7)
    centred = pca(True)
    print(f"\nreconstruction error [rad] at M = 1, 11, 18: centred {centred.recon_error[[0, 10, 17]].round(4)}, "
          f"uncentred {basis.recon_error[[0, 10, 17]].round(4)}")
    assert basis.recon_error[0] > 3 * centred.recon_error[0]  # the first uncentred feature is the mean posture
    assert np.all(basis.recon_error[1:] >= centred.recon_error[1:] - 1e-12)  # centring is optimal at every M


def test_uncentred_pca_selects_the_same_plateau_and_a_threshold_m_close_by():
    plateau, threshold = chosen("plateau", center=False), chosen("threshold", center=False)
    print(f"\nuncentred: plateau M = {plateau.dims}, threshold M = {threshold.dims} (centred "
          f"{chosen('plateau').dims}, {chosen('threshold').dims})")
    centred_recon = int(re.search(r"M_recon = (\d+) ", chosen("plateau").rule)[1])
    uncentred_recon = int(re.search(r"M_recon = (\d+) ", plateau.rule)[1])
    assert plateau.dims == SHARED_SQUAT_PLATEAU_M and centred_recon <= uncentred_recon < DISSERTATION_M
    assert abs(threshold.dims - chosen("threshold").dims) <= 1 and threshold.dims < DISSERTATION_M


@pytest.mark.parametrize(("cfg", "message"), [
    ({"rule": "knee"}, r"unknown rule 'knee'; rules: task, plateau, threshold, fixed, held"),
    ({"rule": "fixed", "fixed_dims": 30}, r"rule = \"fixed\" with fixed_dims = 30 but the candidates are 1..21"),
    ({"growth_tolerance": 1.5}, r"growth_tolerance = 1.5 but it is a fraction .* use 0 <= growth_tolerance < 1"),
])
def test_bad_rule_settings(cfg, message):
    with pytest.raises(InputError, match=message):
        select(pca(True), **cfg)


def test_uncentred_pca_with_a_fractional_component_count_is_an_error():
    from plugins.features.estimators import SynergyPCA

    with pytest.raises(InputError, match=r"n_components = 0.9 but center = False takes a whole number"):
        SynergyPCA(n_components=0.9, center=False).fit(retargeted_squat().joint_pos)
