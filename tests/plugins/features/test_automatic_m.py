"""``max_components = 0``: M from the data and the robot (the data's rank on the joints they move), not HOAP-2's 21.

Synthetic joint angles with known structure: ``rank`` synergies on the moved joints, some joints held constant
(one exactly, one with rounding noise of 1e-17 rad, as a retarget leaves a robot's wrists), more joints than 21.
The real case (G1's squat: 23 of 29 joints moved, M = 23) is in tests/plugins/test_squat_g1.py.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.errors import DataError
from pipeline.stages import StageContext
from plugins.features import IcaExtractor, NmfExtractor, PcaExtractor
from plugins.features._frames import stack_frames
from plugins.features._rank import UNMOVED_RAD, data_rank, moved_joints

pytestmark = [pytest.mark.filterwarnings("ignore:SynergyNMF.*stopped at max_iter"),
              pytest.mark.filterwarnings("ignore:FastICA did not converge")]


def angles(T: int = 400, n: int = 30, rank: int = 24, still: tuple[int, ...] = (3, 17), seed: int = 0) -> np.ndarray:
    """``rank`` random synergies on the joints not in ``still``; those hold 0.4 rad, but the first 0 rad with
    noise of 1e-17 rad (below :data:`UNMOVED_RAD`)."""
    rng = np.random.default_rng(seed)
    moved = [j for j in range(n) if j not in still]
    q = np.full((T, n), 0.4)
    q[:, moved] = 0.2 + rng.normal(size=(T, rank)) @ rng.normal(scale=0.2, size=(rank, len(moved)))
    if still:
        q[:, still[0]] = rng.choice([0.0, 1e-17], size=T)
    return q


def trajectory(q: np.ndarray) -> RobotTrajectory:
    T, n = q.shape
    return RobotTrajectory(robot="hoap2", joint_names=tuple(f"j{i}" for i in range(n)), rate=100.0,
                           base_pos=np.zeros((T, 3)), base_quat=np.tile([1.0, 0, 0, 0], (T, 1)), joint_pos=q)


def extract(cls: Any, q: np.ndarray, **options: Any) -> FeatureBasis:
    return cls(cls.Config(plot=False, **options)).extract([trajectory(q)], StageContext(seed=0, show_progress=False))


def test_unmoved_joints_are_those_whose_range_is_rounding() -> None:
    q = angles()
    assert 0 < np.ptp(q[:, 3]) <= UNMOVED_RAD and np.ptp(q[:, 17]) == 0.0
    frames = stack_frames([trajectory(q)], "pca")
    assert np.flatnonzero(~moved_joints(frames)).tolist() == [3, 17]
    assert data_rank(frames) == 24
    assert data_rank(frames, np.zeros(30)) == 25  # about the zero posture the mean posture is one more direction


def test_the_automatic_m_is_the_rank_of_the_moved_joints_not_21() -> None:
    """30 joints, 2 never moved, 24 synergies about a mean posture: M = 24 for the centred PCA and ICA, 25 for the
    uncentred PCA and NMF (the mean posture, or its offset from the shift, is one more direction); before, 21."""
    q = angles()
    for cls, options, m in ((PcaExtractor, {}, 24), (PcaExtractor, {"center": False}, 25), (IcaExtractor, {}, 24),
                            (NmfExtractor, {"max_iter": 20}, 25)):
        basis = extract(cls, q, **options)
        prep = basis.preprocessing
        assert basis.components.shape == (30, m), (cls.name, options)
        assert prep["data_rank"] == m and prep["unmoved_joints"] == ["j3", "j17"], (cls.name, options)
    pca = extract(PcaExtractor, q)
    assert pca.recon_error[-1] < 1e-12 and pca.recon_error[-2] > 1e-3  # every synergy, and each one needed
    assert np.abs(pca.components[[3, 17]]).max() < 1e-12  # no feature moves a joint the data never move
    uncentred = extract(PcaExtractor, q, center=False)
    assert uncentred.recon_error[-1] < 1e-12  # the held joint's 0.4 rad is carried (by the mean-posture feature)


def test_fewer_synergies_and_fewer_frames_give_fewer_features() -> None:
    assert extract(PcaExtractor, angles(rank=5)).components.shape == (30, 5)
    assert extract(PcaExtractor, angles(T=12)).components.shape == (30, 11)  # 12 centred frames have rank 11
    assert extract(PcaExtractor, angles(T=12), center=False).components.shape == (30, 12)


def test_a_robot_with_21_moved_joints_keeps_all_21() -> None:
    """HOAP-2's case (its retargets move all 21 joints): the same M as the old min(n, 21)."""
    assert extract(PcaExtractor, angles(n=21, rank=21, still=())).components.shape == (21, 21)


def test_an_explicit_m_above_the_rank_is_kept_and_its_extra_features_carry_nothing() -> None:
    q = angles(rank=5)
    basis = extract(PcaExtractor, q, max_components=8)
    assert basis.components.shape == (30, 8) and basis.preprocessing["data_rank"] == 5
    assert np.allclose(basis.preprocessing["eigenvalues_rad2"][5:], 0.0, atol=1e-20)
    with pytest.raises(DataError, match=r"max_components = 13 but the data have only 12 frames"):
        extract(PcaExtractor, angles(T=12), max_components=13)


def test_data_that_move_no_joint_give_one_feature() -> None:
    frames = stack_frames([trajectory(np.full((20, 4), 0.1))], "pca")
    assert not moved_joints(frames).any() and data_rank(frames) == 0
    assert extract(PcaExtractor, np.full((20, 4), 0.1)).components.shape == (4, 1)
