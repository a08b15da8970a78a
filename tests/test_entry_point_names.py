"""Each built-in plugin's entry point is named after its module (one name per idea, issue #21).

The ``synergy`` entry-point table of ``pyproject.toml`` maps a name to a module under ``plugins/``. The name is
the module's own name, or the module's name followed by ``_<stage>`` (``riley`` -> ``riley_retarget``), so that
``SYNERGY_DISABLE_PLUGINS`` and the error messages that quote an entry-point name point at the right folder.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pipeline.stages import STAGES

from .conftest import REPO


def entry_points(pyproject: Path) -> dict[str, str]:
    """The ``[project.entry-points.synergy]`` table of ``pyproject``: entry-point name -> module path."""
    table = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["entry-points"]["synergy"]
    return {str(name): str(module) for name, module in table.items()}


def misnamed(points: dict[str, str]) -> list[str]:
    """Entry points whose name is neither their module's name nor that name followed by ``_<stage>``."""
    bad = []
    for name, module in sorted(points.items()):
        leaf = module.rsplit(".", 1)[-1]
        if name != leaf and name not in {f"{leaf}_{stage}" for stage in STAGES}:
            bad.append(f"{name} = {module!r}: name it {leaf!r} (or {leaf}_<stage>)")
    return bad


def test_the_naming_rule_catches_a_swapped_name() -> None:
    points = {"manipulability_select": "plugins.select_manipulability", "riley_retarget": "plugins.riley",
              "c3d_ingest": "plugins.c3d_ingest", "features": "plugins.features", "riley_learn2": "plugins.riley"}
    assert misnamed(points) == [
        "manipulability_select = 'plugins.select_manipulability': name it 'select_manipulability' "
        "(or select_manipulability_<stage>)",
        "riley_learn2 = 'plugins.riley': name it 'riley' (or riley_<stage>)"]


def test_every_builtin_entry_point_is_named_after_its_module() -> None:
    points = entry_points(REPO / "pyproject.toml")
    assert len(points) >= 10, points  # the table was read, not an empty stand-in
    assert misnamed(points) == []


def test_every_builtin_entry_point_names_a_module_of_the_source_tree() -> None:
    missing = []
    for name, module in entry_points(REPO / "pyproject.toml").items():
        path = REPO.joinpath(*module.split("."))
        if not (path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()):
            missing.append(f"{name} = {module!r}")
    assert missing == []
