"""The pca, nmf and ica feature plugins on the shared squat (retargeted to HOAP-2) and on synthetic data."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.decomposition import FactorAnalysis, KernelPCA

import plugins.features
from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.errors import ConfigError, DataError, InputError, PluginError
from pipeline.plugins import build_registry
from pipeline.stages import StageContext
from pipeline.testing import check_artifact_roundtrip, check_deterministic, check_plugin_class
from plugins.features import IcaExtractor, NmfExtractor, PcaExtractor, sklearn_extractor
from plugins.features.extractors import IcaConfig, NmfConfig, PcaConfig
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.trc_ingest import TrcIngester

from ...conftest import clip

SQUAT = clip("addbiomech_subject4_squats1.trc")
ONE_DEG, HALF_DEG = np.radians(1.0), np.radians(0.5)
pytestmark = pytest.mark.filterwarnings("ignore:SynergyNMF.*stopped at max_iter")


def trajectory(q: np.ndarray, names: tuple[str, ...] | None = None, robot: str = "hoap2") -> RobotTrajectory:
    T, n = q.shape
    return RobotTrajectory(robot=robot, joint_names=names or tuple(f"j{i}" for i in range(n)), rate=100.0,
                           base_pos=np.zeros((T, 3)), base_quat=np.tile([1.0, 0, 0, 0], (T, 1)), joint_pos=q)


def low_rank(T: int = 300, n: int = 8, rank: int = 3, seed: int = 0) -> RobotTrajectory:
    """Joint angles that are exactly a mean posture plus ``rank`` non-Gaussian synergies."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4 * np.pi, T)
    latent = np.column_stack([np.sin(t), np.sign(np.sin(3 * t)), rng.uniform(-1, 1, T)])[:, :rank]
    return trajectory(0.3 + latent @ rng.normal(scale=0.3, size=(rank, n)))


def extract(cls: Any, trajs: list[RobotTrajectory], seed: int = 0, **options: Any) -> FeatureBasis:
    return cls(cls.Config(plot=False, **options)).extract(trajs, StageContext(seed=seed, show_progress=False))


@pytest.fixture(scope="module")
def squat() -> RobotTrajectory:
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(SQUAT, StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext())


@pytest.fixture(scope="module")
def bases(squat: RobotTrajectory) -> dict[str, FeatureBasis]:
    return {cls.name: extract(cls, [squat]) for cls in (PcaExtractor, NmfExtractor, IcaExtractor)}


@pytest.mark.parametrize("cls", [PcaExtractor, NmfExtractor, IcaExtractor])
def test_plugin_classes_conform(cls: Any) -> None:
    check_plugin_class(cls)


def test_the_hook_registers_pca_nmf_ica_like_any_plugin() -> None:
    registry = build_registry([("features", plugins.features, "synergy 0.1.0 (plugins.features)")])
    assert registry.names("features") == ["ica", "nmf", "pca"]
    assert registry.get("features", "nmf").as_dict()["options"] == [
        "max_components", "plot", "shift", "recon", "init", "max_iter", "tol"]


def test_pca_error_falls_with_m_and_vanishes_at_n(squat: RobotTrajectory, bases: dict[str, FeatureBasis]) -> None:
    basis = bases["pca"]
    assert basis.components.shape == (21, 21) and basis.joint_names == squat.joint_names
    assert np.all(np.diff(basis.recon_error) <= 1e-12)
    assert basis.recon_error[-1] < 1e-10
    assert np.allclose(basis.offset, squat.joint_pos.mean(axis=0))


def test_pca_basis_is_the_eigenvectors_of_the_covariance(squat: RobotTrajectory,
                                                         bases: dict[str, FeatureBasis]) -> None:
    W = bases["pca"].components
    X = squat.joint_pos - squat.joint_pos.mean(axis=0)
    C = X.T @ X / len(X)
    lam, V = np.linalg.eigh(C)
    lam, V = lam[::-1], V[:, ::-1]
    assert np.allclose(W.T @ W, np.eye(21), atol=1e-12)
    assert np.allclose(np.abs(np.sum(W * V, axis=0)), 1.0, atol=1e-8)  # the squat's eigenvalues are distinct
    assert np.allclose(C @ W, W * lam, atol=1e-12)
    # eq. 5.3: the error left with m features is the trace of C minus the first m eigenvalues
    assert np.allclose(bases["pca"].recon_error**2 * 21, np.clip(lam.sum() - np.cumsum(lam), 0, None), atol=1e-12)


def test_the_squat_needs_few_features(bases: dict[str, FeatureBasis]) -> None:
    pca = bases["pca"].preprocessing
    assert pca["features_below_1deg"] < 10  # "less than 10 dimensions" for every captured movement (5.3.1)
    assert pca["features_below_1deg"] <= pca["features_below_0_5deg"] <= 15
    for method in ("nmf", "ica"):
        prep, err = bases[method].preprocessing, bases[method].recon_error
        assert prep["features_below_1deg"] == int(np.flatnonzero(err < ONE_DEG)[0]) + 1
        assert prep["features_below_0_5deg"] == int(np.flatnonzero(err < HALF_DEG)[0]) + 1


def test_pca_recovers_a_known_low_rank_structure() -> None:
    traj = low_rank()
    pca = extract(PcaExtractor, [traj])
    assert pca.recon_error[1] > 1e-3 and pca.recon_error[2] < 1e-12
    ica = extract(IcaExtractor, [traj])
    assert ica.components.shape == (8, 3)  # M = the rank of the data
    assert ica.recon_error[2] < 1e-12
    # the ICA basis spans the same subspace as the first three principal components
    P = pca.components[:, :3]
    assert np.allclose(P @ (P.T @ ica.components), ica.components, atol=1e-10)


def test_nmf_features_are_non_negative_and_offset_is_the_shift(squat: RobotTrajectory,
                                                               bases: dict[str, FeatureBasis]) -> None:
    basis = bases["nmf"]
    assert np.all(basis.components >= 0) and np.allclose(np.linalg.norm(basis.components, axis=0), 1.0)
    assert np.array_equal(basis.offset, squat.joint_pos.min(axis=0))
    assert np.all(np.diff(basis.recon_error) <= 1e-12)
    refit = np.array(basis.preprocessing["refit_recon_error"])
    assert refit.shape == (21,) and np.all(np.diff(refit) <= 1e-12)  # warm-started path: never worse
    assert np.all(basis.recon_error[:5] > refit[:5])  # not nested: the first m of 21 features are no m-NMF
    assert basis.recon_error[-1] <= refit[-1] + 1e-9  # the same basis at m = M, best coefficients


def test_nmf_refit_and_limits_options(squat: RobotTrajectory) -> None:
    from pipeline.robot import load_robot

    basis = extract(NmfExtractor, [squat], max_components=3, shift="limits", recon="refit")
    robot = load_robot("hoap2")
    assert np.array_equal(basis.offset, [robot.lower[robot.joint_names.index(n)] for n in squat.joint_names])
    truncated = basis.preprocessing["truncate_recon_error"]
    assert len(truncated) == 3 and truncated[-1] <= basis.recon_error[-1] + 1e-9
    assert basis.preprocessing["shift"] == "limits" and basis.preprocessing["recon"] == "refit"


def test_ica_matches_pca_with_all_its_features(squat: RobotTrajectory, bases: dict[str, FeatureBasis]) -> None:
    ica = extract(IcaExtractor, [squat], max_components=10)
    assert ica.recon_error[-1] == pytest.approx(bases["pca"].recon_error[9], rel=1e-9)
    assert np.all(np.diff(ica.recon_error) <= 1e-12)
    assert np.all(np.diff(ica.preprocessing["explained_variance_ratio"]) <= 0)
    assert bases["ica"].preprocessing["converged"]


def test_many_trajectories_are_stacked(squat: RobotTrajectory, bases: dict[str, FeatureBasis]) -> None:
    half = squat.n_frames // 2
    parts = [dataclasses.replace(squat, base_pos=squat.base_pos[s], base_quat=squat.base_quat[s],
                                 joint_pos=squat.joint_pos[s], fit_error=None)
             for s in (slice(0, half), slice(half, None))]
    basis = extract(PcaExtractor, parts)
    assert basis.preprocessing["frames_per_trajectory"] == [half, squat.n_frames - half]
    assert np.allclose(basis.components, bases["pca"].components, atol=1e-8)
    assert np.allclose(basis.recon_error, bases["pca"].recon_error, atol=1e-12)


@pytest.mark.parametrize(("cls", "options"),
                         [(PcaExtractor, {}), (IcaExtractor, {}), (NmfExtractor, {"max_components": 4})])
def test_deterministic_under_a_seed_and_round_trips(squat: RobotTrajectory, tmp_path: Path, cls: Any,
                                                    options: dict[str, Any]) -> None:
    basis = check_deterministic(lambda: extract(cls, [squat], seed=7, **options))
    loaded = check_artifact_roundtrip(basis, tmp_path / "basis")
    assert isinstance(loaded, FeatureBasis) and loaded.method == cls.name


def test_plot_is_written_only_when_asked(tmp_path: Path) -> None:
    traj = low_rank()
    for cls in (PcaExtractor, NmfExtractor):
        cls(cls.Config(max_components=3)).extract([traj], StageContext(extras_dir=tmp_path / cls.name))
        assert (tmp_path / cls.name / "recon_error.png").stat().st_size > 1000
    PcaExtractor(PcaConfig(plot=False)).extract([traj], StageContext(extras_dir=tmp_path / "none"))
    assert not (tmp_path / "none").exists()


def test_sklearn_extractor_makes_a_plugin_from_any_linear_decomposition() -> None:
    fa_cls = sklearn_extractor("factor_analysis", lambda m, seed: FactorAnalysis(m, random_state=seed),
                               doc="Factor analysis of the joint angles.")
    assert fa_cls.__name__ == "FactorAnalysisExtractor" and fa_cls.__module__ == __name__
    check_plugin_class(fa_cls)
    basis = extract(fa_cls, [low_rank()], max_components=3)
    assert basis.method == "factor_analysis" and basis.components.shape == (8, 3)
    assert basis.recon_error[-1] < 1e-3
    kpca = sklearn_extractor("kernel_pca", lambda m, seed: KernelPCA(m, kernel="rbf"))
    with pytest.raises(PluginError, match=r"KernelPcaExtractor \(kernel_pca\): KernelPCA has no components_ or "
                                          r"mixing_ after fit; a feature plugin needs a linear decomposition"):
        extract(kpca, [low_rank()], max_components=2)


# -- bad input ---------------------------------------------------------------------------------
def test_no_trajectories() -> None:
    with pytest.raises(InputError, match=r"\[features\] pca: no trajectories to fit; add a \[retarget\] table"):
        extract(PcaExtractor, [])


def test_empty_and_one_frame_trajectories() -> None:
    good = low_rank()
    with pytest.raises(DataError, match=r"\[features\] nmf: trajectory 1 has no frames; remove it from "
                                        r"\[features\] input or rerun the retarget stage"):
        extract(NmfExtractor, [good, trajectory(np.zeros((0, 8)))])
    with pytest.raises(DataError, match=r"only 1 frame in all; a feature basis needs at least 2 frames"):
        extract(PcaExtractor, [trajectory(np.zeros((1, 8)))])


def test_trajectories_must_share_robot_and_joints() -> None:
    a = low_rank()
    names = list(a.joint_names)
    renamed = dataclasses.replace(a, joint_names=(*names[:-1], "elbow"))
    with pytest.raises(DataError, match=r"trajectory 1 lacks \['j7'\] and has extra \['elbow'\] compared with "
                                        r"trajectory 0; every trajectory must have the same joint_names"):
        extract(PcaExtractor, [a, renamed])
    swapped = dataclasses.replace(a, joint_names=(names[1], names[0], *names[2:]))
    with pytest.raises(DataError, match=r"same joints in another order \(column 0 is 'j1', not 'j0'\)"):
        extract(IcaExtractor, [a, swapped])
    with pytest.raises(DataError, match=r"trajectory 1 is for robot 'kid' but trajectory 0 is for 'hoap2'"):
        extract(PcaExtractor, [a, dataclasses.replace(a, robot="kid")])


def test_max_components_must_fit_the_joints_frames_and_rank() -> None:
    traj = low_rank()
    with pytest.raises(ConfigError, match=r"\[features\] pca: max_components = 9 but the trajectories have n = 8 "
                                          r"joints; a basis has at most n features — set max_components to 1..8, "
                                          r"or 0 for the data's rank: min\(n, T, r\), r the numerical rank of "
                                          r"the joints the data move"):
        extract(PcaExtractor, [traj], max_components=9)
    with pytest.raises(ConfigError, match=r"max_components = -1"):
        extract(NmfExtractor, [traj], max_components=-1)
    with pytest.raises(DataError, match=r"\[features\] pca: max_components = 6 but the data have only 5 frames; "
                                        r"set max_components to at most 5"):
        extract(PcaExtractor, [trajectory(traj.joint_pos[:5])], max_components=6)
    with pytest.raises(DataError, match=r"\[features\] ica: max_components = 4 but the centred data have rank 3 "
                                        r"\(ICA whitening keeps at most the rank\); set max_components to at most 3"):
        extract(IcaExtractor, [traj], max_components=4)


def test_nmf_refuses_data_it_cannot_take(squat: RobotTrajectory) -> None:
    with pytest.raises(DataError, match=r"\[features\] nmf: NMF needs non-negative data, but with shift = 'none' "
                                        r"\d+ joints go below 0: [a-z_]+ \(-[\d.e-]+ rad\).*; set \[features\] "
                                        r"shift = \"min\""):
        extract(NmfExtractor, [squat], shift="none")
    low = squat.joint_pos.copy()
    low[:, squat.joint_names.index("r_knee")] -= 3.0
    with pytest.raises(DataError, match=r"with shift = 'limits' 1 joints go below its lower joint limit: r_knee "
                                        r"\(-[\d.]+ rad\); set \[features\] shift = \"min\", or retarget within"):
        extract(NmfExtractor, [dataclasses.replace(squat, joint_pos=low)], shift="limits")
    with pytest.raises(DataError, match=r"shift = \"limits\" but robot 'hoap2' has no joints \['j0'"):
        extract(NmfExtractor, [low_rank()], shift="limits")


def test_configs_are_dataclasses_with_defaults() -> None:
    assert IcaConfig().fun == "logcosh" and NmfConfig().shift == "min" and PcaConfig().max_components == 0
