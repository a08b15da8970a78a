"""models/hoap2/generate.py takes the parameter JSON as an argument: without one it reads the copy beside the script,
and a missing or wrong file is one line naming it and what to pass (exit code 2), with nothing written.

The script runs from a copy in a temporary folder, so "beside the script" is a folder the test controls.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "models" / "hoap2" / "generate.py"


def _run(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    script = folder / "generate.py"
    shutil.copyfile(SCRIPT, script)
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, cwd=folder,
                          timeout=60)


def _one_line_error(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("generate.py: "), proc.stderr
    return lines[0]


def test_without_a_path_and_no_copy_beside_it_says_what_to_pass(tmp_path: Path) -> None:
    line = _one_line_error(_run(tmp_path))
    assert f"no hoap2_parameters.json in {tmp_path}" in line
    assert "pass the path of your copy" in line and "PATH/TO/hoap2_parameters.json" in line
    assert "../" not in line
    assert not (tmp_path / "hoap2.xml").exists()


def test_without_a_path_it_reads_the_copy_beside_the_script(tmp_path: Path) -> None:
    (tmp_path / "hoap2_parameters.json").write_text('{"links": []}')
    line = _one_line_error(_run(tmp_path))
    assert f"{tmp_path / 'hoap2_parameters.json'} is not a HOAP-2 parameter file (it lacks fixed_joints, joints, " \
           "primary_source, summary)" in line
    assert not (tmp_path / "hoap2.xml").exists()


@pytest.mark.parametrize(("content", "problem"), [
    (None, "cannot read {path}: No such file or directory"),
    ("{not json", "{path} is not JSON"),
    ("[1, 2]", "{path} is not a HOAP-2 parameter file"),
])
def test_a_missing_or_wrong_file_is_one_line_naming_it(tmp_path: Path, content: str | None, problem: str) -> None:
    path = tmp_path / "given" / "params.json"
    if content is not None:
        path.parent.mkdir()
        path.write_text(content)
    line = _one_line_error(_run(tmp_path, str(path), "-o", str(tmp_path / "out.xml")))
    assert problem.format(path=path) in line and line.endswith("pass the path of hoap2_parameters.json")
    assert not (tmp_path / "out.xml").exists()
