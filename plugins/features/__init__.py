"""Feature plugins (dissertation 5.2): ``pca``, ``nmf``, ``ica``, and a helper for any linear scikit-learn method.

- :mod:`.estimators`: scikit-learn estimators :class:`SynergyPCA`, :class:`SynergyNMF`, :class:`SynergyICA`;
- :mod:`.extractors`: the FeatureExtractor plugins :class:`PcaExtractor`, :class:`NmfExtractor`, :class:`IcaExtractor`;
- :mod:`.sklearn_extractor`: :func:`sklearn_extractor` (a plugin from an estimator factory) and its base class.

Registered through the entry-point group ``synergy`` like any third-party plugin (docs/writing-a-feature-plugin.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pipeline import hookimpl
from pipeline.stages import FeatureExtractor
from plugins.features.extractors import IcaExtractor, NmfExtractor, PcaExtractor
from plugins.features.sklearn_extractor import ExtractorConfig, SklearnExtractor, sklearn_extractor

if TYPE_CHECKING:
    from plugins.features.estimators import SynergyICA, SynergyNMF, SynergyPCA

__all__ = ["ExtractorConfig", "IcaExtractor", "NmfExtractor", "PcaExtractor", "SklearnExtractor", "SynergyICA",
           "SynergyNMF", "SynergyPCA", "sklearn_extractor", "synergy_feature_extractors"]


def __getattr__(name: str) -> Any:
    """The estimators, imported (with scikit-learn) on first use rather than when the plugins are listed."""
    if name in ("SynergyICA", "SynergyNMF", "SynergyPCA"):
        from plugins.features import estimators

        return getattr(estimators, name)
    raise AttributeError(f"module 'plugins.features' has no attribute {name!r}")


@hookimpl
def synergy_feature_extractors() -> list[type[FeatureExtractor]]:
    return [PcaExtractor, NmfExtractor, IcaExtractor]
