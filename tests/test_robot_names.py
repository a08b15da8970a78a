"""A robot is data: no joint, site, body or geom name of any bundled robot (models/*/robot.toml: HOAP-2, kid, the
Unitree G1, ...) in the code, and the default robot's name in one constant only.

The scanner reads every string literal (docstrings and f-string parts too) of every .py under pipeline/ and plugins/
and splits it into identifier-like tokens; a token equal to a name of models/hoap2/hoap2.xml is a hit. Names that are
also the pipeline's own vocabulary are not hits: the semantic keypoints (robot.toml [frames] keys, e.g. ``pelvis``,
``head``), and ``root``, a word the motion-capture formats use for their root segment (the free joint's name is read
from robot.toml ``base_joint``).
"""

from __future__ import annotations

import ast
import re
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from .conftest import REPO

HOAP2 = REPO / "models" / "hoap2"
ROBOTS = sorted(p.parent.name for p in (REPO / "models").glob("*/robot.toml"))
CODE = ("pipeline", "plugins")
TOKEN = re.compile(r"[A-Za-z0-9_]+")


def model_names(mjcf: Path) -> set[str]:
    """Names of the joints, sites, bodies and geoms of an MJCF file."""
    root = ET.parse(mjcf).getroot()
    tags = ("joint", "freejoint", "site", "body", "geom")
    return {el.get("name", "") for tag in tags for el in root.iter(tag)} - {""}


def vocabulary(robot_toml: Path) -> set[str]:
    """Names the code may write: the semantic keypoints of robot.toml [frames], and ``root``."""
    return set(tomllib.loads(robot_toml.read_text())["frames"]) | {"root"}


def python_files(root: Path, folders: tuple[str, ...] = CODE) -> list[Path]:
    return sorted(p for folder in folders for p in (root / folder).rglob("*.py") if "models" not in p.parts)


def docstring_nodes(tree: ast.AST) -> set[int]:
    """ids of the docstring constants of a module and its classes and functions."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def literal_hits(path: Path, names: set[str], docstrings: bool = True) -> list[tuple[int, str]]:
    """(line, name) for each name that is a token of a string literal of ``path`` (docstrings too unless told)."""
    hits: set[tuple[int, str]] = set()
    tree = ast.parse(path.read_text(), str(path))
    skip = set() if docstrings else docstring_nodes(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            hits.update((node.lineno, tok) for tok in TOKEN.findall(node.value) if tok in names)
    return sorted(hits)


def scan(root: Path, names: set[str], folders: tuple[str, ...] = CODE, docstrings: bool = True) -> list[str]:
    """``path:line: name`` for every hit under ``root``'s ``folders``."""
    return [f"{p.relative_to(root)}:{line}: {name}" for p in python_files(root, folders)
            for line, name in literal_hits(p, names, docstrings)]


def robot_names(robot: str) -> set[str]:
    """The MJCF names of bundled robot ``robot`` (its robot.toml ``mjcf``) less the vocabulary."""
    folder = REPO / "models" / robot
    toml = folder / "robot.toml"
    return model_names(folder / tomllib.loads(toml.read_text())["mjcf"]) - vocabulary(toml)


def hoap2_names() -> set[str]:
    return robot_names("hoap2")


def test_the_scanner_finds_planted_names(tmp_path: Path) -> None:
    names = hoap2_names()
    assert {"r_elbow", "l_sole", "r_hand", "r_hand_col0", "waist_pitch", "chest_site"} <= names
    assert not {"pelvis", "head", "right_hand", "root"} & names  # vocabulary, not robot names
    package = tmp_path / "plugins" / "planted"
    package.mkdir(parents=True)
    (package / "arm.py").write_text('"""Moves the r_elbow."""\n'
                                    'ARM = ("r_shoulder_pitch", "pelvis")\n'
                                    'def geom(side: str) -> str:\n'
                                    '    return f"{side} r_hand_col0"  # the fist\n'
                                    '# a comment naming l_knee is no literal\n')
    (package / "clean.py").write_text('FRAME = "right_hand"\nWORDS = "the root of the elbow"\n')
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "gen.py").write_text('J = "l_knee"\n')  # models/ holds the robots: not scanned
    assert scan(tmp_path, names) == ["plugins/planted/arm.py:1: r_elbow", "plugins/planted/arm.py:2: r_shoulder_pitch",
                                     "plugins/planted/arm.py:4: r_hand_col0"]
    assert scan(tmp_path, names, docstrings=False) == ["plugins/planted/arm.py:2: r_shoulder_pitch",
                                                       "plugins/planted/arm.py:4: r_hand_col0"]
    (package / "default.py").write_text('"""Runs on ``hoap2``."""\nROBOT = "hoap2"\n'
                                        'def f(robot: str = "hoap2") -> None:\n    """As on hoap2."""\n')
    assert scan(tmp_path, {"hoap2"}, docstrings=False) == ["plugins/planted/default.py:2: hoap2",
                                                           "plugins/planted/default.py:3: hoap2"]


def test_every_bundled_robot_is_scanned() -> None:
    assert {"hoap2", "kid", "g1"} <= set(ROBOTS)
    g1 = robot_names("g1")
    assert {"left_knee_joint", "right_wrist_yaw_joint", "waist_roll_joint", "torso_link", "left_foot_box_collision",
            "right_hand_collision", "left_wrist_site", "floating_base_joint"} <= g1
    assert not {"pelvis", "left_foot", "right_palm", "root"} & g1  # G1's [frames] keys: vocabulary


@pytest.mark.parametrize("robot", ROBOTS)
def test_no_joint_site_body_or_geom_name_of_a_bundled_robot_in_the_code(robot: str) -> None:
    hits = scan(REPO, robot_names(robot))
    assert not hits, (f"{robot} names in code (declare them in models/{robot}/robot.toml "
                      "[groups]/[frames]/[tasks]):\n" + "\n".join(hits))


def test_the_default_robot_is_named_once() -> None:
    """Outside docstrings (which may show a config using it), "hoap2" is written once: DEFAULT_ROBOT."""
    hits = scan(REPO, {"hoap2"}, docstrings=False)
    assert len(hits) == 1 and hits[0].startswith("pipeline/resources.py:"), hits
    line = int(hits[0].split(":")[1])
    tree = ast.parse((REPO / "pipeline" / "resources.py").read_text())
    (assign,) = [n for n in tree.body if isinstance(n, ast.Assign) and n.lineno == line]
    assert [t.id for t in assign.targets if isinstance(t, ast.Name)] == ["DEFAULT_ROBOT"]
