"""Start-up stays light: which heavy libraries a command imports (counted in a fresh interpreter, never timed;
the times are benchmarks/cli_startup.py's)."""

from __future__ import annotations

from benchmarks.cli_startup import heavy_imports


def test_help_imports_no_heavy_library():
    assert heavy_imports(["--help"]) == []
    assert heavy_imports(["run", "--help"]) == []


def test_listing_plugins_imports_no_scikit_learn_matplotlib_numba_or_dask():
    for args in (["plugins"], ["plugins", "riley", "--json"]):
        heavy = set(heavy_imports(args))
        assert "numpy" in heavy, heavy  # the probe sees the imports: the plugin classes are loaded
        assert not heavy & {"sklearn", "matplotlib", "numba", "dask", "tqdm"}, heavy
