"""Every module of ``pipeline/`` has a test module (issue #21: "a test module per core module").

The modules are listed from the tree (every ``pipeline/**/*.py`` but the ``__init__.py`` re-export files). A module
is covered when ``tests/**/test_<name>.py`` exists for its own name, or for the name of the package that holds it
(``pipeline/render/job.py`` by ``tests/test_render.py``: a package is one concept), or when it has an entry in
:data:`TESTED_BY` (a test named after a behaviour, checked to reach the module) or in :data:`TRIVIAL` (a module with
nothing to test on its own, and why). A new module needs one of the three; the failure says which modules lack it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

from .conftest import REPO

TESTED_BY: dict[str, str] = {
    # module: the test module that exercises it under a behaviour's name. Checked: the test names the module
    # (a dotted path, ``python -m``) or imports it, directly or through at most two modules of this repository.
    "pipeline/artifact_files.py": "tests/test_store.py",  # hostile meta.json / arrays.npz, through pipeline.store
    "pipeline/bridge/ack_loss.py": "tests/bridge/test_link_faults.py",
    "pipeline/bridge/bridge.py": "tests/bridge/test_handshake.py",
    "pipeline/bridge/emulator.py": "tests/bridge/test_handshake.py",  # the real emulator over loopback
    "pipeline/cli_plugins.py": "tests/test_cli_options.py",  # `synergy plugins NAME` lists the options
    "pipeline/control/_arrays.py": "tests/control/test_pseudo_inverse.py",  # the shape and finiteness errors
    "pipeline/learning/_checks.py": "tests/learning/test_pgpe.py",  # its messages, through PGPE's arguments
    "pipeline/options.py": "tests/test_cli_options.py",
    "pipeline/planning/footstep_plan.py": "tests/plugins/test_mujoco_footsteps.py",
    "pipeline/planning/footsteps.py": "tests/plugins/test_mujoco_footsteps.py",
    "pipeline/robot/description.py": "tests/robot/test_groups.py",
    "pipeline/robot/feasibility.py": "tests/plugins/test_riley_quality.py",
    "pipeline/robot/limits.py": "tests/robot/test_playback.py",  # the one limit check, as each caller raises it
    "pipeline/robot/simulation.py": "tests/robot/test_standing.py",
    "pipeline/stages.py": "tests/test_plugins.py",  # the stage interfaces every plugin is checked against
    "pipeline/testing.py": "tests/plugins/features/test_extractors.py",  # the conformance checks, used by plugins
}

TRIVIAL: dict[str, str] = {
    # module: why it needs no test of its own.
    "pipeline/hookspecs.py": "hook declarations only, no behaviour (pluggy checks every implementation against "
                             "them when tests/test_plugins.py builds the registry)",
}


def pipeline_modules(root: Path = REPO) -> list[str]:
    """Every ``pipeline/**/*.py`` but ``__init__.py``, as repository-relative POSIX paths, sorted."""
    return sorted(p.relative_to(root).as_posix() for p in (root / "pipeline").rglob("*.py")
                  if p.name != "__init__.py" and "__pycache__" not in p.parts)


def named_test_modules(root: Path = REPO) -> set[str]:
    """The ``<name>`` of every ``tests/**/test_<name>.py``."""
    return {p.stem.removeprefix("test_") for p in (root / "tests").rglob("test_*.py")}


def uncovered(modules: Iterable[str], names: set[str], tested_by: Mapping[str, str],
              trivial: Mapping[str, str]) -> list[str]:
    """The modules with no test named after them or their package and no entry in either list."""
    out = []
    for module in modules:
        path = Path(module)
        package = path.parent.name if path.parent.as_posix() != "pipeline" else ""
        if path.stem in names or (package and package in names) or module in tested_by or module in trivial:
            continue
        out.append(module)
    return out


def dotted(module: str) -> str:
    return module.removesuffix(".py").removesuffix("/__init__").replace("/", ".")


def source_of(name: str, root: Path = REPO) -> Path | None:
    """The file of the repository module ``name`` (``a.b`` -> ``a/b.py`` or ``a/b/__init__.py``), if any."""
    base = root.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imported(path: Path, root: Path = REPO) -> set[str]:
    """The repository modules ``path`` imports anywhere in it (``from a import b`` counts ``a`` and ``a.b``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = list(path.relative_to(root).with_suffix("").parts)[:-1]  # what a relative import starts from
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package[:len(package) - node.level + 1]
                base = ".".join([*parent, *([node.module] if node.module else [])])
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return {name for name in names if source_of(name, root) is not None}


def reaches(test: Path, module: str, root: Path = REPO, steps: int = 3) -> bool:
    """Whether ``test`` names ``module`` or imports it, directly or through at most ``steps`` - 1 repository
    modules in between (a plugin's test reaches the core module that the plugin's private module imports)."""
    target = dotted(module)
    if target in test.read_text(encoding="utf-8"):
        return True
    seen: set[str] = set()
    frontier = imported(test, root)
    for _ in range(steps):
        if target in frontier:
            return True
        seen |= frontier
        frontier = {name for done in frontier if (src := source_of(done, root)) is not None
                    for name in imported(src, root)} - seen
    return False


def test_every_pipeline_module_has_a_test_module() -> None:
    modules = pipeline_modules()
    assert len(modules) > 50 and "pipeline/control/preview.py" in modules  # the tree was read
    missing = uncovered(modules, named_test_modules(), TESTED_BY, TRIVIAL)
    assert missing == [], (
        "pipeline modules without a test module: " + ", ".join(missing) + ". Write tests/**/test_<name>.py, or add "
        "the module to TESTED_BY (the test that exercises it) or TRIVIAL (why it needs none) in " + Path(__file__).name)


def test_the_lists_name_modules_that_exist() -> None:
    modules = set(pipeline_modules())
    stale = sorted((set(TESTED_BY) | set(TRIVIAL)) - modules)
    assert stale == [], f"entries for modules that are gone (moved or renamed? update the entry): {stale}"
    assert not set(TESTED_BY) & set(TRIVIAL)
    assert all(len(reason) > 20 for reason in TRIVIAL.values())  # a reason, not a placeholder


def test_each_tested_by_entry_names_a_test_that_reaches_its_module() -> None:
    wrong = []
    for module, test in sorted(TESTED_BY.items()):
        path = REPO / test
        if not (path.is_file() and path.name.startswith("test_")):
            wrong.append(f"{module}: {test} is not a test module")
        elif not reaches(path, module):
            wrong.append(f"{module}: {test} neither names it nor imports it (directly or through two modules)")
    assert wrong == []


def test_the_rule_finds_a_module_without_a_test(tmp_path: Path) -> None:
    """The checks on a small fabricated tree: what counts as covered, and what reaching a module means."""
    for rel in ("pipeline/render/job.py", "pipeline/control/preview.py", "pipeline/control/lonely.py",
                "pipeline/gaps.py", "pipeline/helper.py", "pipeline/__init__.py", "pipeline/render/__init__.py",
                "tests/test_render.py", "tests/control/test_preview.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    (tmp_path / "pipeline/helper.py").write_text("from . import gaps\n")
    (tmp_path / "pipeline/render/job.py").write_text("from pipeline.control import preview\n")
    (tmp_path / "tests/test_uses_helper.py").write_text("import pipeline.helper\n")
    (tmp_path / "tests/test_render.py").write_text("from pipeline.render import job\n")
    modules = pipeline_modules(tmp_path)
    assert modules == ["pipeline/control/lonely.py", "pipeline/control/preview.py", "pipeline/gaps.py",
                       "pipeline/helper.py", "pipeline/render/job.py"]
    names = named_test_modules(tmp_path)
    assert uncovered(modules, names, {}, {}) == ["pipeline/control/lonely.py", "pipeline/gaps.py",
                                                 "pipeline/helper.py"]
    assert uncovered(modules, names, {"pipeline/gaps.py": "x"}, {"pipeline/control/lonely.py": "y"}) == [
        "pipeline/helper.py"]
    uses_helper = tmp_path / "tests/test_uses_helper.py"
    assert reaches(uses_helper, "pipeline/helper.py", tmp_path)  # imported
    assert reaches(uses_helper, "pipeline/gaps.py", tmp_path)  # through pipeline.helper
    assert not reaches(uses_helper, "pipeline/control/lonely.py", tmp_path)
    assert reaches(tmp_path / "tests/test_render.py", "pipeline/control/preview.py", tmp_path)
    assert not reaches(tmp_path / "tests/test_render.py", "pipeline/control/preview.py", tmp_path, steps=1)
