"""pipeline.resources: the bundled robots, clips and marker sets, and its one-line error for a broken install."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.resources import DATA, MARKERSETS, MODELS, ResourceError, bundled
from pipeline.robot.description import available_robots, find_robot

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("package", "parts", "checkout"), [
    (MODELS, ("hoap2", "robot.toml"), "models/hoap2/robot.toml"),
    (MODELS, ("kid", "scene.xml"), "models/kid/scene.xml"),
    (DATA, ("cmu_basketball_dribble_shoot.c3d",), "data/cmu_basketball_dribble_shoot.c3d"),
    (MARKERSETS, ("markersets", "cmu41.toml"), "plugins/riley/markersets/cmu41.toml"),
])
def test_bundled_files_are_the_checkouts_files(package: str, parts: tuple[str, ...], checkout: str) -> None:
    path = bundled(package, *parts)
    assert path.is_file()
    assert path.read_bytes() == (REPO / checkout).read_bytes()


def test_the_robots_are_found_through_the_bundled_models() -> None:
    assert {"hoap2", "kid"} <= set(available_robots())
    assert find_robot("hoap2") == bundled(MODELS, "hoap2", "robot.toml")


def test_a_bundled_folder_is_a_folder() -> None:
    assert (bundled(MODELS) / "hoap2" / "hoap2.xml").is_file()
    assert bundled(DATA).is_dir()


def test_a_missing_file_names_it_the_package_and_the_fix() -> None:
    with pytest.raises(ResourceError) as caught:
        bundled(MODELS, "hoap3", "robot.toml")
    message = str(caught.value)
    assert "'hoap3/robot.toml'" in message and MODELS in message and "pip install" in message
    assert "\n" not in message
    assert caught.value.evidence == {"package": MODELS, "path": "hoap3/robot.toml"}


@pytest.mark.parametrize("package", ["synergy_assets.robots", "no_such_package.models"])
def test_a_missing_package_says_it_is_not_installed(package: str) -> None:
    with pytest.raises(ResourceError, match=f"the bundled package '{package}' is not installed; reinstall"):
        bundled(package)


def test_code_run_from_a_source_tree_reads_that_trees_models_and_data():
    """The checkout's own folders come first (so a copy on PYTHONPATH never reads another checkout's files)."""
    from pipeline.resources import _source_folder

    assert _source_folder(MODELS) == REPO / "models" and _source_folder(DATA) == REPO / "data"
    assert bundled(MODELS, "hoap2", "robot.toml") == REPO / "models" / "hoap2" / "robot.toml"
    assert _source_folder("plugins.riley") is None  # marker sets are found through their package
