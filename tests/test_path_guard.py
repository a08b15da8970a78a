"""The path guard of tests/_path_guard.py: which opens count as outside the checkout, and that it fails a run."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from ._path_guard import PathGuard, enabled
from .conftest import REPO


def test_enabled_by_ci_or_strict_paths():
    assert enabled({"CI": "true"}) and enabled({"CI": "True"}) and enabled({"SYNERGY_STRICT_PATHS": "1"})
    assert not enabled({}) and not enabled({"CI": "false"}) and not enabled({"SYNERGY_STRICT_PATHS": "0"})


def test_siblings_and_shared_folders_are_outside_and_caches_temp_and_installs_are_not(tmp_path):
    work = tmp_path / "work"
    guard = PathGuard(work / "synergy", original=Path("/elsewhere/main"), temp="/tmp",
                      allowed=work / "bags")
    outside = [work / "shared" / "data" / "x.c3d", work / "other" / "file", work / "synergy-old" / "a.py",
               Path("/work/shared/data/mocap/c3d/x.c3d"), Path("/elsewhere/shared/y"), Path("/elsewhere/main/data/z")]
    inside = [work / "synergy" / "tests" / "data" / "x.c3d", work / "synergy", work / ".cache" / "pip" / "x",
              work / ".venv" / "lib" / "site.py", work / "bags" / "evo.bag", Path("/proc/self/stat"),
              Path("/dev/null"), Path(sys.prefix) / "lib", Path("/tmp/pytest-of-me/x")]
    assert [p for p in outside if not guard.outside(str(p))] == []
    assert [p for p in inside if guard.outside(str(p))] == []


def test_a_checkout_in_the_temporary_folder_may_use_it_but_not_its_shared_sibling():
    guard = PathGuard(Path("/tmp/synergy"), temp="/tmp")
    assert not guard.outside("/tmp/pytest-of-me/test_x0/out.npz") and not guard.outside("/tmp/tmpab12/x")
    assert guard.outside("/tmp/shared/data/mocap/c3d/x.c3d")
    below = PathGuard(Path("/tmp/bare/synergy"), temp="/tmp")
    assert below.outside("/tmp/bare/shared/x") and below.outside("/tmp/bare/notes.txt")
    assert not below.outside("/tmp/pytest-of-me/x")


def test_audit_hook_records_the_test_and_path_and_ignores_descriptors(tmp_path):
    guard = PathGuard(tmp_path / "repo", temp=str(tmp_path / "tmp"))
    guard.pytest_runtest_logstart("tests/x.py::test_y")
    guard.audit("open", (str(tmp_path / "shared" / "a.c3d"), "r", 0))
    guard.audit("os.listdir", (os.fsencode(tmp_path / "shared"),))
    guard.audit("open", (3, "r", 0))
    guard.audit("open", (str(tmp_path / "repo" / "data" / "b.c3d"), "r", 0))
    guard.audit("exec", (str(tmp_path / "shared"),))
    assert guard.violations == [("tests/x.py::test_y", str(tmp_path / "shared" / "a.c3d")),
                                ("tests/x.py::test_y", str(tmp_path / "shared"))]


def test_a_run_whose_test_reads_beside_the_checkout_fails_and_names_it(tmp_path):
    repo, shared = tmp_path / "work" / "repo", tmp_path / "work" / "shared"
    repo.mkdir(parents=True)
    shared.mkdir()
    (shared / "clip.c3d").write_text("data")
    (repo / "conftest.py").write_text(textwrap.dedent("""
        from pathlib import Path

        from tests._path_guard import install


        def pytest_configure(config):
            install(config, Path(__file__).parent)
    """))
    (repo / "test_reads.py").write_text(textwrap.dedent("""
        from pathlib import Path


        def test_reads_the_sibling():
            try:  # a read whose error is swallowed is still caught
                (Path(__file__).parent.parent / "shared" / "clip.c3d").read_bytes()
                open(Path(__file__).parent.parent / "shared" / "missing.c3d")
            except OSError:
                pass


        def test_reads_its_own_folder():
            assert (Path(__file__).parent / "conftest.py").read_text()
    """))
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "SYNERGY_STRICT_PATHS", "SYNERGY_EXTERNAL_BAGS",
                                                             "SYNERGY_ORIGINAL_CHECKOUT")}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])

    def run(**extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(repo)],
                              cwd=repo, env={**env, **extra}, capture_output=True, text=True)

    off = run()
    assert off.returncode == 0 and "2 passed" in off.stdout, off.stdout + off.stderr
    on = run(SYNERGY_STRICT_PATHS="1")
    assert on.returncode == 1 and "2 passed" in on.stdout, on.stdout + on.stderr
    assert "synergy path guard: 2 open(s) outside the checkout" in on.stderr
    assert f"test_reads.py::test_reads_the_sibling: {shared / 'clip.c3d'}" in on.stderr
    assert str(shared / "missing.c3d") in on.stderr and "test_reads_its_own_folder" not in on.stderr
    assert run(CI="true").returncode == 1


def test_the_import_system_listing_a_sys_path_entry_is_not_a_read_but_opening_a_file_there_is(tmp_path, monkeypatch):
    outside = tmp_path / "shared" / "src"  # e.g. an older editable install's .pth pointing beside the checkout
    monkeypatch.syspath_prepend(str(outside))
    guard = PathGuard(tmp_path / "repo", temp=str(tmp_path / "tmp"))
    guard.audit("os.listdir", (str(outside),))
    guard.audit("os.scandir", (str(outside),))
    assert guard.violations == []
    guard.audit("open", (str(outside / "mod.py"), "r", 0))
    guard.audit("os.listdir", (str(outside / "sub"),))
    assert [p for _, p in guard.violations] == [str(outside / "mod.py"), str(outside / "sub")]
