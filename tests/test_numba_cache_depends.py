"""numba's disk cache (``@njit(cache=True)``) is keyed on the compiled function's own source file only: a compiled
function that calls a compiled function, or reads a constant, of another of our modules keeps running the old code
from its cache after that other module changes (numba freezes globals and links callees into the caller's cache
entry). So every such module states the hash of each module its compiled code depends on, in a line

    # numba-cache-depends: <path from the repository root> sha256=<first 16 hex digits>

and this test fails when the dependency's source no longer has that hash. Updating the line is what invalidates the
caller's cache (its file changes), so the fix the message names is also the cure."""

from __future__ import annotations

import ast
import hashlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [ROOT / "pipeline", ROOT / "plugins"]
PACKAGES = {"pipeline": ROOT / "pipeline", "plugins": ROOT / "plugins",
            "synergy_cpg_biped": ROOT / "plugins" / "cpg_biped" / "src" / "synergy_cpg_biped"}
STAMP = re.compile(r"^# numba-cache-depends: (\S+) sha256=([0-9a-f]{16})$", re.M)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _module_file(module: str) -> Path | None:
    head, _, rest = module.partition(".")
    base = PACKAGES.get(head)
    if base is None:
        return None
    path = base.joinpath(*rest.split(".")) if rest else base
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _compiled(fn: ast.FunctionDef) -> bool:
    for d in fn.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit") and isinstance(d, ast.Call) and any(
                k.arg == "cache" and isinstance(k.value, ast.Constant) and k.value.value for k in d.keywords):
            return True
    return False


def dependencies(path: Path) -> set[Path]:
    """The modules of ours whose names the cached compiled functions of ``path`` use (functions or constants)."""
    tree = ast.parse(path.read_text())
    imported: dict[str, Path] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            source = _module_file(node.module)
            if source is not None:
                imported.update({a.asname or a.name: source for a in node.names})
    used: set[Path] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and _compiled(node):
            names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
            used |= {imported[n] for n in names & set(imported)}
    # a module-level alias read by the compiled code (MAX_COND = GRAM_MAX_COND) counts too
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in imported:
            targets = {t.id for t in node.targets if isinstance(t, ast.Name)}
            compiled = [f for f in ast.walk(tree) if isinstance(f, ast.FunctionDef) and _compiled(f)]
            if any(isinstance(n, ast.Name) and n.id in targets for f in compiled for n in ast.walk(f)):
                used.add(imported[node.value.id])
    return used - {path}


def cached_modules() -> list[Path]:
    return sorted(p for base in SOURCES for p in base.rglob("*.py") if "cache=True" in p.read_text())


def test_every_cached_compiled_module_states_the_hash_of_what_it_depends_on() -> None:
    problems = []
    for path in cached_modules():
        stamps = {ROOT / rel: digest for rel, digest in STAMP.findall(path.read_text())}
        for dep in sorted(dependencies(path)):
            rel = dep.relative_to(ROOT).as_posix()
            if stamps.get(dep) != _digest(dep):
                problems.append(f"{path.relative_to(ROOT)}: its cached numba code uses {rel}, which changed (or is "
                                f"not stated): put the line '# numba-cache-depends: {rel} sha256={_digest(dep)}' in "
                                "it (that edit also invalidates its numba cache)")
        for dep in stamps:
            if dep not in dependencies(path):
                problems.append(f"{path.relative_to(ROOT)}: states a dependency on {dep.relative_to(ROOT)} its "
                                "compiled code does not use; remove that line")
    assert not problems, "\n".join(problems)


def test_the_scan_finds_the_known_cross_module_uses() -> None:
    """The check is not vacuous: the exact IK step calls the passes' compiled kernels, and the punch's compiled
    rates read the pseudo-inverse's conditioning bound."""
    ik = ROOT / "pipeline" / "robot" / "ik"
    assert ik / "compiled_step.py" in dependencies(ik / "compiled_active_set.py")
    assert ROOT / "pipeline" / "control" / "pseudo_inverse.py" in dependencies(
        ROOT / "plugins" / "punch" / "compiled_rates.py")
    assert not dependencies(ik / "compiled_step.py")
