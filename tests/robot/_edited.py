"""A bundled robot with one edit to its robot.toml, for the tests of what loading and the tasks refuse."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..conftest import REPO


def edited_robot_folder(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """A copy of models/<name> in ``tmp_path`` whose robot.toml has the first ``old`` replaced by ``new`` (``old`` must
    occur, so that an edit cannot silently miss)."""
    folder = tmp_path / name
    shutil.copytree(REPO / "models" / name, folder)
    toml = folder / "robot.toml"
    text = toml.read_text()
    assert old in text, f"{old!r} is not in models/{name}/robot.toml"
    toml.write_text(text.replace(old, new, 1))
    return folder
