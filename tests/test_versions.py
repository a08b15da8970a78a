"""pipeline.versions: the library versions every benchmark results line records."""

from __future__ import annotations

import json
import platform
from importlib import metadata

import numpy as np
import pytest

from pipeline.versions import KEY_DISTRIBUTIONS, library_versions, results_line


def test_the_key_libraries_have_their_installed_versions() -> None:
    versions = library_versions()
    assert list(versions) == ["python", *KEY_DISTRIBUTIONS]
    assert versions["python"] == platform.python_version()
    assert versions["numpy"] == metadata.version("numpy") == np.__version__
    assert {"synergy", "numpy", "scipy", "mujoco", "pin", "scikit-learn"} <= set(versions)


def test_extra_distributions_come_after_and_a_missing_one_says_so() -> None:
    versions = library_versions("synergy-cpg-biped", "no-such-distribution-xyz")
    assert list(versions)[-2:] == ["synergy-cpg-biped", "no-such-distribution-xyz"]
    assert versions["synergy-cpg-biped"] == metadata.version("synergy-cpg-biped")
    assert versions["no-such-distribution-xyz"] == "not installed"


def test_a_results_line_is_the_row_plus_its_versions() -> None:
    line = results_line({"benchmark": "b", "n": np.int64(3), "x": np.float32(0.5), "ok": np.bool_(True)})
    assert "\n" not in line
    assert json.loads(line) == {"benchmark": "b", "n": 3, "x": 0.5, "ok": True, "versions": library_versions()}


def test_a_value_json_cannot_write_is_refused() -> None:
    with pytest.raises(TypeError, match="object is not JSON serializable"):
        results_line({"benchmark": "b", "value": object()})
