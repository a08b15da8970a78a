"""Start-up stays light: which heavy libraries a command imports (counted in a fresh interpreter, never timed;
the times are benchmarks/cli_startup.py's)."""

from __future__ import annotations

from benchmarks.cli_startup import heavy_imports


def test_help_imports_no_heavy_library():
    assert heavy_imports(["--help"]) == []
    assert heavy_imports(["run", "--help"]) == []


HEAVY_FOR_LISTING = {"mujoco", "pinocchio", "scipy", "sklearn", "matplotlib", "dask", "numba", "tqdm", "rosbags"}
"""What listing the plugins or one plugin's options must not import (the plugins import them in the methods that
run a stage; their Config dataclasses, which ``synergy plugins NAME`` reads, need none of them)."""


def test_listing_plugins_imports_no_mujoco_pinocchio_scipy_scikit_learn_matplotlib_or_dask():
    for args in (["plugins"], ["plugins", "--json"], ["plugins", "riley"], ["plugins", "riley", "--json"]):
        heavy = set(heavy_imports(args))
        assert "numpy" in heavy, heavy  # the probe sees the imports: the plugin classes are loaded
        assert not heavy & HEAVY_FOR_LISTING, (args, heavy)


def test_the_options_of_the_plugins_that_run_physics_are_listed_without_the_heavy_libraries():
    for name in ("manipulability", "squat", "execute:mujoco", "execute:punch", "learn:punch", "ingest:rosbag"):
        heavy = set(heavy_imports(["plugins", name]))
        assert "numpy" in heavy, heavy
        assert not heavy & HEAVY_FOR_LISTING, (name, heavy)
