"""The built-in feature plugins ``pca``, ``nmf`` and ``ica`` (dissertation 5.2, 5.2.1, Fig. 5.2).

Each fits its estimator (:mod:`plugins.features.estimators`) to the frames of all input trajectories
stacked (same robot, same joints), and returns a FeatureBasis ``q ≈ offset + W y`` with ``W`` (n, M) one
feature per column, in the estimator's order, and ``recon_error[m-1]`` the RMS error [rad] over frames
and joints when only the first m features are used (every m = 1..M). Joint angles are used as they are
(radians, not scaled), as in the dissertation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from pipeline.errors import DataError
from pipeline.stages import StageContext
from plugins.features._frames import Array, Frames
from plugins.features.sklearn_extractor import ExtractorConfig, SklearnExtractor

if TYPE_CHECKING:  # scikit-learn is imported when an estimator is made, not when the plugins are listed
    from plugins.features.estimators import SynergyICA, SynergyNMF, SynergyPCA


@dataclass(frozen=True)
class PcaConfig(ExtractorConfig):
    center: bool = True
    """Centre the data on the mean posture (the covariance); false: the dissertation's printed uncentred
    ``C_q = (1/T) Σ q qᵀ`` (eq. 5.2–5.3), offset zero."""


class PcaExtractor(SklearnExtractor):
    """PCA: eigenvectors of the joint covariance, largest eigenvalue first (eq. 5.2–5.3); offset = mean posture.

    By default the data are centred on the mean posture, so ``C_q`` of eq. 5.3 is the covariance. With
    ``center = false`` it is the dissertation's printed ``C_q = (1/T) Σ q qᵀ``, the second moment about the
    zero posture, and the offset is zero. ``W`` is orthonormal either way, and ``recon_error[m-1]`` is
    ``sqrt((tr C_q - Σ_{i≤m} λ_i) / n)``: eq. 5.3 per joint, as an RMS in radians (about the mean posture, or
    about zero when uncentred).
    """

    name = "pca"
    version = "0.1.0"
    Config: ClassVar[type[Any]] = PcaConfig
    config: PcaConfig

    def make_estimator(self, n_components: int, frames: Frames, ctx: StageContext) -> SynergyPCA:
        from plugins.features.estimators import SynergyPCA

        return SynergyPCA(n_components=n_components, center=self.config.center)

    def rank_origin(self, frames: Frames) -> Array | None:
        """The mean posture (None) when centred, the zero posture when not."""
        return None if self.config.center else np.zeros(len(frames.joint_names))

    def details(self, estimator: Any, frames: Frames) -> dict[str, Any]:
        centred = bool(self.config.center)
        return {"centered": centred,
                "offset": "mean posture over all frames" if centred else "zero (uncentred C_q = (1/T) sum q q^T)",
                "eigenvalues_rad2": [float(v) for v in estimator.explained_variance_],
                "explained_variance_ratio": [float(v) for v in estimator.explained_variance_ratio_],
                "order": "eigenvalue of the covariance, largest first"}


@dataclass(frozen=True)
class IcaConfig(ExtractorConfig):
    fun: Literal["logcosh", "exp", "cube"] = "logcosh"
    """FastICA contrast function."""
    max_iter: int = 1000
    tol: float = 1e-4


class IcaExtractor(SklearnExtractor):
    """ICA: FastICA after PCA whitening, sources ordered by the variance they carry; offset = mean posture.

    ``W`` is FastICA's mixing matrix (columns ``a_i``, not orthogonal), sorted by ``‖a_i‖²``, the variance of
    the data each unit-variance source carries alone (see :class:`SynergyICA`). ``recon_error`` uses the
    least-squares reconstruction with the first m columns; at m = M it equals PCA's error with M features
    (same whitened subspace). M is at most the rank of the centred data. FastICA's start is seeded by the run's seed.
    """

    name = "ica"
    version = "0.1.0"
    Config: ClassVar[type[Any]] = IcaConfig
    config: IcaConfig

    def component_limit(self, frames: Frames) -> tuple[int | None, str]:
        rank = int(np.linalg.matrix_rank(frames.X - frames.X.mean(axis=0)))
        return rank, f"the centred data have rank {rank} (ICA whitening keeps at most the rank)"

    def make_estimator(self, n_components: int, frames: Frames, ctx: StageContext) -> SynergyICA:
        from plugins.features.estimators import SynergyICA

        cfg = self.config
        return SynergyICA(n_components=n_components, fun=cfg.fun, max_iter=cfg.max_iter, tol=cfg.tol,
                          random_state=ctx.seed)

    def details(self, estimator: Any, frames: Frames) -> dict[str, Any]:
        return {"centered": True, "offset": "mean posture over all frames", "whitening": "PCA (unit variance)",
                "order": "variance carried by each source, |a_i|^2, largest first",
                "explained_variance_ratio": [float(v) for v in estimator.explained_variance_ratio_],
                "n_iter": estimator.n_iter_, "converged": estimator.converged_}


@dataclass(frozen=True)
class NmfConfig(ExtractorConfig):
    shift: Literal["min", "limits", "none"] = "min"
    """Make the data non-negative: "min" subtracts each joint's minimum over the data, "limits" the robot's
    lower joint limit (the same origin for every clip), "none" nothing (the data must be ≥ 0)."""
    recon: Literal["truncate", "refit"] = "truncate"
    """recon_error[m-1]: "truncate" = error with the first m columns of this W (what a later stage that takes
    W[:, :m] gets); "refit" = error of the m-feature NMF fitted on its own (how many NMF features the motion
    needs; its basis is what max_components = m gives). The other curve is kept in preprocessing."""
    init: Literal["nndsvda", "nndsvd", "nndsvdar", "random"] = "nndsvda"
    max_iter: int = 200
    """Coordinate-descent sweeps per fit on the path (scikit-learn's default)."""
    tol: float = 1e-4


class NmfExtractor(SklearnExtractor):
    """NMF: non-negative features of the shifted joint angles; offset = the shift (per-joint minimum by default).

    NMF is not nested: the best m-feature NMF is not the first m columns of a larger one. The fit walks
    m = 1..M (each fit warm-started from the previous, see :class:`SynergyNMF`); ``W`` is the M-feature fit,
    columns ordered by their share of the data. With ``recon = "truncate"`` (default) ``recon_error[m-1]``
    is what the artifact promises: the error with the first m columns of this ``W`` (coefficients by
    non-negative least squares per frame). The error of the m-feature fit on the path, which is what NMF
    with m features can do (rerun with ``max_components = m`` to get that basis), is ``refit_recon_error``
    in ``preprocessing``; ``recon = "refit"`` swaps the two. Both are upper bounds: fits stop at ``max_iter``.
    Cost: M NMF fits plus M·T small NNLS solves (about 2 s for 1346 frames × 21 joints at M = 21).
    """

    name = "nmf"
    version = "0.1.0"
    Config: ClassVar[type[Any]] = NmfConfig
    config: NmfConfig

    def make_estimator(self, n_components: int, frames: Frames, ctx: StageContext) -> SynergyNMF:
        from plugins.features.estimators import SynergyNMF

        cfg = self.config
        shift = "min" if cfg.shift == "min" else self._shift(frames)
        return SynergyNMF(n_components=n_components, shift=shift, init=cfg.init, max_iter=cfg.max_iter,
                          tol=cfg.tol, random_state=ctx.seed)

    def rank_origin(self, frames: Frames) -> Array | None:
        """The shift: each joint's minimum ("min"), its lower limit ("limits") or zero ("none")."""
        return frames.X.min(axis=0) if self.config.shift == "min" else self._shift(frames)

    def _shift(self, frames: Frames) -> Array:
        names = frames.joint_names
        if self.config.shift == "none":
            shift, what = np.zeros(len(names)), "0"
            fix = "set [features] shift = \"min\" (each joint shifted by its minimum)"
        else:
            from pipeline.robot import load_robot

            robot = load_robot(frames.robot)
            unknown = [n for n in names if n not in robot.joint_names]
            if unknown:
                raise DataError(f"[features] nmf: shift = \"limits\" but robot {frames.robot!r} has no joints "
                                f"{unknown}; use shift = \"min\"", joints=unknown)
            shift = np.array([robot.lower[robot.joint_names.index(n)] for n in names])
            what, fix = "its lower joint limit", "set [features] shift = \"min\", or retarget within the limits"
        low = frames.X.min(axis=0) - shift
        bad = np.flatnonzero(low < 0)
        if bad.size:
            listed = ", ".join(f"{names[j]} ({low[j]:.3g} rad)" for j in bad[:5]) + (" ..." if bad.size > 5 else "")
            raise DataError(f"[features] nmf: NMF needs non-negative data, but with shift = "
                            f"{self.config.shift!r} {bad.size} joints go below {what}: {listed}; {fix}",
                            joints=[names[j] for j in bad], shift=self.config.shift)
        return shift

    def errors(self, estimator: Any, frames: Frames, W: Array, offset: Array) -> dict[str, Array]:
        from plugins.features.estimators import nnls_coefficients

        X = frames.X - offset
        truncate = np.array([np.sqrt(np.mean((X - nnls_coefficients(X, W[:, :m]) @ W[:, :m].T) ** 2))
                             for m in range(1, W.shape[1] + 1)])
        refit = np.asarray(estimator.path_errors_, dtype=np.float64)
        if self.config.recon == "refit":
            return {"recon_error": refit, "truncate_recon_error": truncate}
        return {"recon_error": truncate, "refit_recon_error": refit}

    def curve_label(self, name: str) -> str:
        refit = "nmf: the m-feature fit (refit)"
        truncate = "nmf: first m columns of the M-feature W (truncate)"
        if name == "recon_error":
            return refit if self.config.recon == "refit" else truncate
        return truncate if name == "truncate_recon_error" else refit

    def details(self, estimator: Any, frames: Frames) -> dict[str, Any]:
        return {"centered": False, "shift": self.config.shift, "offset": f"shift ({self.config.shift})",
                "recon": self.config.recon,
                "recon_error": "RMS over frames and joints of q - q_hat [rad]; truncate: q_hat = offset + W[:, :m] y "
                               "with y >= 0 by least squares per frame; refit: the m-feature NMF fit of the path",
                "order": "share of the data |y_i| |w_i| in the M-feature fit, largest first",
                "n_iter": estimator.n_iter_, "fits_at_max_iter": estimator.n_unconverged_,
                "max_iter": self.config.max_iter}
