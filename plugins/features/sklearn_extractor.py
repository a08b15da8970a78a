"""Any linear scikit-learn decomposition as a feature plugin: :class:`SklearnExtractor`, :func:`sklearn_extractor`.

::

    from sklearn.decomposition import FactorAnalysis
    from plugins.features import sklearn_extractor

    FactorAnalysisExtractor = sklearn_extractor(
        "factor_analysis", lambda m, seed: FactorAnalysis(n_components=m, random_state=seed))

The estimator is fitted to the frames of all input trajectories stacked, ``X`` (T, n) [rad]. The basis
``W`` (n, M) is ``mixing_`` when the estimator has one (FastICA), otherwise ``components_.T``; the offset
is ``mean_``, else ``shift_``, else zero. Features keep the estimator's order. ``recon_error[m-1]`` is
the RMS error (over frames and joints) of the least-squares reconstruction with the first m columns of
``W`` (:func:`projection_errors`). A nonlinear method (KernelPCA, Isomap) has no ``W`` and cannot be used.
"""

from __future__ import annotations

import re
import sys
from abc import abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np
from threadpoolctl import threadpool_limits

from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.errors import PluginError
from pipeline.option_checks import check_ranges
from pipeline.stages import FeatureExtractor, StageContext
from plugins.features._frames import Array, Frames, features_below, projection_errors, resolve_components, stack_frames
from plugins.features._rank import data_rank, unmoved_joint_names

ERROR_DEFINITION = ("RMS over frames and joints of q - q_hat [rad], q_hat = offset + W[:, :m] y with y the "
                    "least-squares coefficients (orthogonal projection onto the span of the first m features)")


@dataclass(frozen=True)
class ExtractorConfig:
    """Options every feature plugin made with :class:`SklearnExtractor` has."""

    max_components: int = 0
    """Number of features M; 0 means the data's rank: min(n, T, r), r the numerical rank of the joints the data move
    (plugins/features/_rank.py; joints they never move add no feature)."""
    plot: bool = True
    """Write recon_error.png (error against the number of features) beside the artifact."""

    def __post_init__(self) -> None:
        check_ranges(self, nonnegative=("max_components",))
        if hasattr(self, "max_iter"):
            check_ranges(self, at_least_one=("max_iter",), nonnegative=("tol",))


class SklearnExtractor(FeatureExtractor):
    """Fits a linear scikit-learn decomposition to the frames of one or many trajectories."""

    Config: ClassVar[type[Any]] = ExtractorConfig
    config: Any

    @abstractmethod
    def make_estimator(self, n_components: int, frames: Frames, ctx: StageContext) -> Any:
        """A fresh, unfitted estimator with ``n_components`` features, seeded from ``ctx.seed``.

        ``frames`` is the data it will be fitted to: check it here and raise a DataError naming the joints.
        """

    def component_limit(self, frames: Frames) -> tuple[int | None, str]:
        """An upper bound on M besides n and T, and why (default: none)."""
        return None, ""

    def rank_origin(self, frames: Frames) -> Array | None:
        """The posture the method decomposes the data about, for the automatic M's rank: None for the mean
        posture (the default: a centred method), else an (n,) array."""
        return None

    def basis(self, estimator: Any, frames: Frames) -> tuple[Array, Array]:
        """``W`` (n, M) and offset (n,) of the fitted estimator."""
        n = len(frames.joint_names)
        if hasattr(estimator, "mixing_"):
            W = np.asarray(estimator.mixing_, dtype=np.float64)
        elif hasattr(estimator, "components_"):
            W = np.asarray(estimator.components_, dtype=np.float64).T
        else:
            raise PluginError(
                f"{type(self).__name__} ({self.name}): {type(estimator).__name__} has no components_ or mixing_ "
                "after fit; a feature plugin needs a linear decomposition q ≈ offset + W y (PCA, NMF, FastICA, "
                "FactorAnalysis, ...) — nonlinear methods such as KernelPCA give no W",
                estimator=type(estimator).__name__)
        for attr in ("mean_", "shift_"):
            if hasattr(estimator, attr):
                offset = np.asarray(getattr(estimator, attr), dtype=np.float64)
                break
        else:
            offset = np.zeros(n)
        if W.ndim != 2 or W.shape[0] != n or offset.shape != (n,):
            raise PluginError(f"{type(self).__name__} ({self.name}): basis has shape {W.shape} and offset "
                              f"{offset.shape}; expected ({n}, M) and ({n},)", shape=list(W.shape))
        return W, offset

    def errors(self, estimator: Any, frames: Frames, W: Array, offset: Array) -> dict[str, Array]:
        """Reconstruction-error curves [rad], m = 1..M: ``recon_error`` and any others (kept in preprocessing)."""
        return {"recon_error": projection_errors(frames.X, offset, W)}

    def details(self, estimator: Any, frames: Frames) -> dict[str, Any]:
        """Method-specific entries for ``preprocessing`` (JSON-able)."""
        return {}

    def curve_label(self, name: str) -> str:
        """Legend of the error curve ``name`` in recon_error.png."""
        return f"{self.name}: first m features" if name == "recon_error" else name.replace("_", " ")

    def extract(self, trajectories: Sequence[RobotTrajectory], ctx: StageContext) -> FeatureBasis:
        frames = stack_frames(trajectories, self.name)
        limit, reason = self.component_limit(frames)
        # (T, n) with n a few dozen joints: BLAS threads cost more than they give (10x slower on a busy machine)
        with threadpool_limits(limits=1, user_api="blas"):
            rank = data_rank(frames, self.rank_origin(frames))
            m = resolve_components(int(self.config.max_components), frames, self.name, limit, reason, rank)
            estimator = self.make_estimator(m, frames, ctx).fit(frames.X)
            W, offset = self.basis(estimator, frames)
            curves = self.errors(estimator, frames, W, offset)
        errors = curves["recon_error"]
        preprocessing: dict[str, Any] = {
            **frames.summary(), "estimator": type(estimator).__name__, "max_components": self.config.max_components,
            "n_components": int(W.shape[1]), "data_rank": rank, "unmoved_joints": unmoved_joint_names(frames),
            "seed": ctx.seed, "scaled": False, "recon_error": ERROR_DEFINITION,
            "features_below_1deg": features_below(errors, np.radians(1.0)),
            "features_below_0_5deg": features_below(errors, np.radians(0.5)),
            **{name: [float(e) for e in curve] for name, curve in curves.items() if name != "recon_error"},
            **self.details(estimator, frames),
        }
        path = ctx.extra_path("recon_error.png") if self.config.plot else None
        if path is not None:
            from plugins.features.plot import plot_recon_error  # Matplotlib only when plotting

            plot_recon_error({self.curve_label(name): curve for name, curve in curves.items()}, path,
                             f"{self.name}: {frames.X.shape[0]} frames, n = {len(frames.joint_names)} joints")
        return FeatureBasis(method=self.name, joint_names=frames.joint_names, components=W, offset=offset,
                            recon_error=errors, preprocessing=preprocessing)


EstimatorFactory = Callable[[int, int], Any]


def sklearn_extractor(name: str, estimator_factory: EstimatorFactory, *, version: str = "0.1.0",
                      doc: str = "", module: str | None = None) -> type[SklearnExtractor]:
    """A FeatureExtractor class named ``name`` that fits ``estimator_factory(n_components, seed)``.

    The class has :class:`ExtractorConfig` (``max_components``, ``plot``), the given ``version`` and a
    docstring whose first line ``synergy plugins`` shows. ``module`` (default: the caller's) is its
    ``__module__``. Subclass :class:`SklearnExtractor` instead for more options or checks.
    """

    def make_estimator(self: SklearnExtractor, n_components: int, frames: Frames, ctx: StageContext) -> Any:
        return estimator_factory(n_components, ctx.seed)

    class_name = "".join(part.capitalize() for part in re.split(r"[_\W]+", name) if part) + "Extractor"
    namespace = {
        "__doc__": doc or f"{name}: a scikit-learn decomposition of the joint angles (made by sklearn_extractor).",
        "__module__": module or sys._getframe(1).f_globals.get("__name__", __name__),
        "__qualname__": class_name, "name": name, "version": version, "Config": ExtractorConfig,
        "make_estimator": make_estimator,
    }
    return cast(type[SklearnExtractor], type(class_name, (SklearnExtractor,), namespace))
