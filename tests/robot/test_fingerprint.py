"""pipeline.robot.fingerprint: the robot's files in a stage's config hash, so --resume sees an edited robot."""

from __future__ import annotations

import shutil
from pathlib import Path

from pipeline.config import parse_config
from pipeline.plugins import get_registry
from pipeline.robot.fingerprint import robot_files, robot_fingerprint
from pipeline.runner import Runner

from ..conftest import clip
from ._edited import edited_robot_folder

REPO = Path(__file__).resolve().parents[2]


def test_bundled_robots_cover_their_toml_mjcf_and_scene():
    for name in ("hoap2", "g1", "kid"):
        names = [p.name for p in robot_files(name)]
        assert names[0] == "robot.toml"
        assert {"scene.xml", f"{name}.xml"} <= set(names)
        assert len(names) == len(set(names))  # scene.xml includes the MJCF: hashed once


def test_fingerprint_follows_toml_xml_and_included_files_but_not_docs(tmp_path):
    folder = tmp_path / "kid"
    shutil.copytree(REPO / "models" / "kid", folder)
    base = robot_fingerprint(folder)
    assert robot_fingerprint("kid") == base  # the bytes, not where they lie

    (folder / "README.md").write_text("edited notes\n")
    assert robot_fingerprint(folder) == base

    xml = folder / "kid.xml"
    original = xml.read_text()
    xml.write_text(original + "\n<!-- edited -->\n")
    assert robot_fingerprint(folder) != base
    xml.write_text(original)
    assert robot_fingerprint(folder) == base

    # a file the MJCF names (a mesh or an include outside the robot's top folder) is followed
    (folder / "parts").mkdir()
    (folder / "parts" / "extra.xml").write_text("<mujoco/>\n")
    opening = '<mujoco model="kid">'
    assert opening in original
    xml.write_text(original.replace(opening, opening + '\n  <include file="parts/extra.xml"/>', 1))
    with_include = robot_fingerprint(folder)
    assert folder / "parts" / "extra.xml" in robot_files(folder)
    (folder / "parts" / "extra.xml").write_text("<mujoco><!-- changed --></mujoco>\n")
    assert robot_fingerprint(folder) != with_include


def _config(tmp_path: Path, robot: Path):
    raw = {"run": {"name": "r", "output": str(tmp_path / "runs"), "robot": str(robot)},
           "ingest": {"plugin": "c3d", "source": str(clip("cmu_basketball_dribble_shoot.c3d")), "plot": False},
           "execute": {"plugin": "mujoco", "plot": False, "duration": 0.2}}
    return parse_config(raw, get_registry())


def test_resume_reruns_stages_after_the_robot_toml_changes(tmp_path):
    robot = edited_robot_folder(tmp_path, "hoap2", "[limits]", "[limits]")  # an unchanged copy
    Runner(_config(tmp_path, robot)).run()
    again = Runner(_config(tmp_path, robot), resume=True).run()
    assert [s.skipped for s in again.stages] == [True, True]

    toml = robot / "robot.toml"
    toml.write_text(toml.read_text() + "\n# a limit retuned by the user\n")
    edited = Runner(_config(tmp_path, robot), resume=True).run()
    assert [s.skipped for s in edited.stages] == [False, False]


def test_fingerprint_follows_the_mjcf_and_scene_robot_toml_names_in_a_subfolder(tmp_path):
    folder = tmp_path / "kid"
    shutil.copytree(REPO / "models" / "kid", folder)
    (folder / "mjcf").mkdir()
    for name in ("kid.xml", "scene.xml"):
        (folder / name).rename(folder / "mjcf" / name)
    toml = folder / "robot.toml"
    toml.write_text(toml.read_text().replace('mjcf = "kid.xml"', 'mjcf = "mjcf/kid.xml"', 1)
                    .replace('scene = "scene.xml"', 'scene = "mjcf/scene.xml"', 1))
    assert {"mjcf/kid.xml", "mjcf/scene.xml"} <= {p.relative_to(folder).as_posix() for p in robot_files(folder)}
    base = robot_fingerprint(folder)
    xml = folder / "mjcf" / "kid.xml"
    xml.write_text(xml.read_text() + "\n<!-- edited -->\n")
    assert robot_fingerprint(folder) != base

