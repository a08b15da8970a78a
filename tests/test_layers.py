"""The layers point one way (issue #21), read from the imports of every module.

Every ``.py`` under ``pipeline/`` and ``plugins/`` (the CPG plugin's sources under ``plugins/cpg_biped/src``; its
own tests and benchmarks are not part of the package) is parsed with :mod:`ast`; every import counts, at module
level or inside a function, ``import x`` and ``from x import y`` (as ``x.y``), relative ones resolved against
the module's package. The rules:

- ``pipeline/`` imports neither ``plugins``, ``benchmarks`` nor the CPG plugin (``synergy_cpg_biped``);
- a module of ``plugins/<p>/`` (or ``plugins/<p>.py``) imports only ``pipeline``, ``plugins.<p>`` itself, the
  standard library and third-party packages (not another plugin, not ``benchmarks``);
- ``synergy_cpg_biped`` imports only ``pipeline``, itself, the standard library and third-party packages;
- there is no top-level private module ``plugins/_*.py`` (a plugin with several modules is a package).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CPG_SRC = Path("plugins") / "cpg_biped" / "src"
KNOWN: dict[str, tuple[str, ...]] = {}
"""Violations still open, each by file and import (the test fails once one is fixed, so the entry goes); none
since ``synergy markerset draft`` reaches the retargeter through the registry (``Retargeter.draft_markerset``)."""
FIRST_PARTY = ("pipeline", "plugins", "benchmarks", "synergy_cpg_biped", "tests", "synergy_assets")
"""Top-level names of this repository's code; any other import is the standard library or a third party."""


@dataclass(frozen=True)
class Import:
    line: int
    target: str
    """The imported module, ``x.y`` for ``from x import y`` (relative imports resolved)."""
    text: str
    """The import as written, for the failure message."""


def module_name(rel: Path) -> str:
    """Dotted module name of the repository file ``rel`` (``plugins/cpg_biped/src/x/y.py`` is ``x.y``)."""
    parts = rel.relative_to(CPG_SRC).parts if rel.is_relative_to(CPG_SRC) else rel.parts
    names = [*parts[:-1], parts[-1].removesuffix(".py")]
    return ".".join(names[:-1] if names[-1] == "__init__" else names)


def collect_imports(source: str, module: str, is_package: bool) -> list[Import]:
    """Every import of ``source`` (the code of ``module``; ``is_package`` for an ``__init__.py``), anywhere in it."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [Import(node.lineno, a.name, f"import {a.name}") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                keep = len(package) - node.level + 1
                if keep <= 0:
                    raise ValueError(f"{module}:{node.lineno}: relative import beyond the top-level package")
                parent = ".".join([*package[:keep], *([node.module] if node.module else [])])
            else:
                parent = node.module or ""
            text = f"from {'.' * node.level}{node.module or ''} import {', '.join(a.name for a in node.names)}"
            found += [Import(node.lineno, parent if a.name == "*" else f"{parent}.{a.name}", text) for a in node.names]
    return sorted(found, key=lambda i: (i.line, i.target))


def _top(target: str) -> str:
    return target.split(".")[0]


def _plugin_of(module: str) -> str:
    """``plugins.<p>`` of a plugin module, ``synergy_cpg_biped`` for the CPG plugin's."""
    parts = module.split(".")
    return parts[0] if parts[0] == "synergy_cpg_biped" else ".".join(parts[:2])


def broken_rule(module: str, target: str) -> str | None:
    """Why ``module`` must not import ``target``, or None when the layers allow it."""
    top = _top(target)
    if top not in FIRST_PARTY or top == "pipeline":
        return None
    if module.split(".")[0] == "pipeline":
        return "pipeline/ imports no plugin and no benchmark"
    own = _plugin_of(module)
    if target == own or target.startswith(own + "."):
        return None
    return "a plugin imports only pipeline, its own package, the standard library and third-party packages"


def _sources() -> list[Path]:
    files = sorted((REPO / "pipeline").rglob("*.py"))
    for path in sorted((REPO / "plugins").rglob("*.py")):
        rel = path.relative_to(REPO)
        if rel.parts[:2] != ("plugins", "cpg_biped") or rel.is_relative_to(CPG_SRC):
            files.append(path)
    return [p for p in files if "__pycache__" not in p.parts]


def violations(files: list[Path], root: Path) -> list[str]:
    """``file:line: import (rule)`` for every import in ``files`` (under ``root``) the layers forbid."""
    out = []
    for path in files:
        rel = path.relative_to(root)
        module = module_name(rel)
        for imp in collect_imports(path.read_text(encoding="utf-8"), module, path.name == "__init__.py"):
            rule = broken_rule(module, imp.target)
            line = f"{rel.as_posix()}:{imp.line}: {imp.text} ({rule})"
            if rule is not None and line not in out:  # once per import statement
                out.append(line)
    return out


def test_the_import_collector_finds_imports_in_functions_and_resolves_relative_ones():
    source = ("import numpy as np\n"
              "from . import _rules\n"
              "def run():\n"
              "    from ..mujoco_execute import MujocoExecutor\n"
              "    import benchmarks.balance\n"
              "class A:\n"
              "    def f(self):\n"
              "        from ._plan import plan_squat\n")
    found = collect_imports(source, "plugins.squat", is_package=True)
    assert [(i.line, i.target) for i in found] == [
        (1, "numpy"), (2, "plugins.squat._rules"), (4, "plugins.mujoco_execute.MujocoExecutor"),
        (5, "benchmarks.balance"), (8, "plugins.squat._plan.plan_squat")]
    assert collect_imports("from .feet import x\n", "plugins.riley.draft", False)[0].target == "plugins.riley.feet.x"
    with pytest.raises(ValueError, match="beyond the top-level package"):
        collect_imports("from ... import x\n", "plugins.squat", is_package=True)


def test_the_rules_flag_each_kind_of_backward_import(tmp_path):
    bad = {"pipeline/bridge/x.py": "def f():\n    from plugins.mujoco_execute import MujocoExecutor\n",
           "pipeline/cli.py": "from benchmarks.__main__ import main\n",
           "plugins/squat/__init__.py": "from plugins.select_manipulability import get_task\nfrom . import _plan\n",
           "plugins/cpg_biped/src/synergy_cpg_biped/model.py": "import plugins.riley\nfrom pipeline import hookimpl\n",
           "plugins/riley/feet.py": "from pipeline.axes import yaw_rotation\nimport numpy\nfrom . import a\n"}
    for rel, text in bad.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    found = violations(sorted(tmp_path.rglob("*.py")), tmp_path)
    assert [v.split(" (")[0] for v in found] == [
        "pipeline/bridge/x.py:2: from plugins.mujoco_execute import MujocoExecutor",
        "pipeline/cli.py:1: from benchmarks.__main__ import main",
        "plugins/cpg_biped/src/synergy_cpg_biped/model.py:1: import plugins.riley",
        "plugins/squat/__init__.py:1: from plugins.select_manipulability import get_task"]


def test_pipeline_never_imports_plugins_and_plugins_import_only_pipeline_and_themselves():
    files = _sources()
    assert len(files) > 100 and any(f.is_relative_to(REPO / CPG_SRC) for f in files)
    found = violations(files, REPO)
    known = [v for v in found if any(v.startswith(f + ":") and f": {t} (" in v for f, ts in KNOWN.items() for t in ts)]
    new = [v for v in found if v not in known]
    assert not new, "imports against the layers (issue #21):\n" + "\n".join(new)
    assert len(known) == sum(len(t) for t in KNOWN.values()), f"a known violation is gone, drop it from KNOWN: {known}"


def test_plugins_has_no_top_level_private_modules():
    private = sorted(p.name for p in (REPO / "plugins").glob("_*.py") if p.name != "__init__.py")
    assert not private, f"top-level private plugin modules {private}: move each into the package of the plugin " \
                        "it serves, or into pipeline/ when several plugins share it"
