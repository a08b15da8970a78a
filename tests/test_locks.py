"""Exclusive folder locks (pipeline.locks) on real files, with a second holder in a thread or another process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from pipeline.errors import OutputError, RunBusyError
from pipeline.locks import folder_lock

from .conftest import REPO


def test_the_lock_file_holds_the_pid_while_held_and_is_removed_after(tmp_path: Path) -> None:
    lock = tmp_path / ".lock"
    with folder_lock(lock, wait=False, what="run folder runs/demo"):
        assert lock.read_text() == f"{os.getpid()}\n"
    assert not lock.exists()


def test_the_lock_is_released_when_the_body_raises(tmp_path: Path) -> None:
    lock = tmp_path / ".lock"
    with pytest.raises(KeyError), folder_lock(lock, wait=False, what="x"):
        raise KeyError("boom")
    with folder_lock(lock, wait=False, what="x"):  # free again at once
        pass
    assert not lock.exists()


def test_a_second_holder_that_does_not_wait_is_refused_naming_the_holder(tmp_path: Path) -> None:
    lock = tmp_path / ".lock"
    with folder_lock(lock, wait=False, what="run folder runs/demo"):
        with pytest.raises(RunBusyError) as info, folder_lock(lock, wait=False, what="run folder runs/demo"):
            pass
        assert lock.exists()  # the refused attempt left the holder's file alone
    message = str(info.value)
    assert message == (f"run folder runs/demo is being written by another synergy process (pid {os.getpid()}); "
                       "wait for it to finish (or stop it) and run again")
    assert info.value.exit_code == 2


def test_another_process_holding_the_lock_is_named_by_its_pid(tmp_path: Path) -> None:
    lock = tmp_path / ".lock"
    holder = textwrap.dedent("""
        import sys
        from pathlib import Path
        from pipeline.locks import folder_lock
        with folder_lock(Path(sys.argv[1]), wait=False, what="x"):
            print("held", flush=True)
            sys.stdin.readline()
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.Popen([sys.executable, "-c", holder, str(lock)], cwd=REPO, env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdin is not None
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(RunBusyError, match=rf"\(pid {proc.pid}\)"), folder_lock(lock, wait=False, what="x"):
            pass
        proc.stdin.write("\n")
        proc.stdin.flush()
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with folder_lock(lock, wait=False, what="x"):  # released when the other process let go
        pass


def test_a_waiting_holder_gets_the_lock_after_the_first_releases(tmp_path: Path) -> None:
    lock = tmp_path / ".folder.lock"
    events: list[str] = []
    first_holds, release = threading.Event(), threading.Event()

    def first() -> None:
        with folder_lock(lock, wait=True, what="x"):
            events.append("first holds")
            first_holds.set()
            release.wait(60)
            events.append("first releases")

    def second() -> None:
        first_holds.wait(60)
        with folder_lock(lock, wait=True, what="x"):
            events.append("second holds")

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    first_holds.wait(60)
    threads[1].join(0.2)  # give the second a chance to (wrongly) take the lock
    release.set()
    for t in threads:
        t.join(60)
    assert events == ["first holds", "first releases", "second holds"]
    assert not lock.exists()


def test_a_link_planted_as_the_lock_file_is_refused_in_one_line(tmp_path: Path) -> None:
    target = tmp_path / "victim.txt"
    target.write_text("keep me")
    lock = tmp_path / ".lock"
    lock.symlink_to(target)
    with pytest.raises(OutputError) as info, folder_lock(lock, wait=False, what="x"):
        pass
    assert str(info.value).startswith(f"cannot lock {lock}: ") and "\n" not in str(info.value)
    assert target.read_text() == "keep me" and lock.is_symlink()


def test_a_missing_folder_is_an_output_error_naming_the_path(tmp_path: Path) -> None:
    lock = tmp_path / "no-such-folder" / ".lock"
    with pytest.raises(OutputError, match=f"cannot lock {lock}: No such file or directory"), \
            folder_lock(lock, wait=False, what="x"):
        pass
