"""The versions a figure was measured with: recorded in every line a benchmark writes to a results file.

The published figures were measured with the versions in ``constraints.txt``; a results line carries its own, so a
figure reproduced with other versions (``pip install`` without the constraints) can be told apart.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Mapping
from importlib import metadata
from typing import Any

KEY_DISTRIBUTIONS = ("synergy", "numpy", "scipy", "mujoco", "pin", "scikit-learn")
"""The distributions whose versions change the figures: the pipeline itself, numerics, simulation, kinematics."""


def library_versions(*extra: str) -> dict[str, str]:
    """``{"python": ..., "synergy": ..., "numpy": ..., ...}`` for :data:`KEY_DISTRIBUTIONS` and the ``extra``
    distribution names (e.g. ``"synergy-cpg-biped"``), in that order; ``"not installed"`` for a missing one."""
    versions = {"python": platform.python_version()}
    for name in (*KEY_DISTRIBUTIONS, *extra):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def results_line(row: Mapping[str, Any], *extra: str) -> str:
    """One JSON line of a results file: ``row`` plus ``"versions"`` (:func:`library_versions` of ``extra``);
    NumPy scalars are written as plain numbers."""
    return json.dumps({**row, "versions": library_versions(*extra)}, default=_plain)


def _plain(value: object) -> object:
    item = getattr(value, "item", None)  # numpy scalars (np.int64, np.bool_, ...)
    if callable(item):
        return item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")
