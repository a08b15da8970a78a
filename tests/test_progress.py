"""Progress bars (pipeline.progress): a tqdm bar on a terminal, nothing when stderr is piped or disabled.

The terminal is a real pseudo-terminal: a child Python process writes its stderr to it.
"""

from __future__ import annotations

import fcntl
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import textwrap
from collections.abc import Iterator

import pytest

from pipeline.progress import counter, progress, progress_enabled

from .conftest import REPO

CHILD = textwrap.dedent("""
    import sys
    from pipeline.progress import counter, progress, progress_enabled
    items = list(progress(range(5), total=5, desc="fitting-bar"))
    with counter(7, initial=2, desc="saving-bar") as bar:
        bar.update(3)
        n = bar.n
    print(progress_enabled(), items == list(range(5)), n)
""")


def run_on_terminal(**env: str) -> tuple[str, str]:
    """Run CHILD with stderr on a pseudo-terminal; (its stdout, what it wrote to the terminal)."""
    clean = {k: v for k, v in os.environ.items() if k != "SYNERGY_NO_PROGRESS"}
    clean["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [clean.get("PYTHONPATH")])])
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a new pty is 0 columns wide
    try:
        proc = subprocess.Popen([sys.executable, "-c", CHILD], cwd=REPO, env={**clean, **env},
                                stdout=subprocess.PIPE, stderr=slave, text=True)
        os.close(slave)  # the child holds the terminal now: reading ends when it exits
        chunks = []
        while select.select([master], [], [], 60)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the child exited and everything was read
                break
            if not chunk:
                break
            chunks.append(chunk)
        out, _ = proc.communicate(timeout=60)
    finally:
        os.close(master)
    terminal = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0, terminal[-2000:]
    return out, terminal


def test_a_terminal_shows_both_bars() -> None:
    out, terminal = run_on_terminal()
    assert out.split() == ["True", "True", "5"]
    assert "fitting-bar" in terminal and "0/5" in terminal  # the bar opens at 0 of its total
    assert "saving-bar" in terminal and "2/7" in terminal  # the counter opens at its initial value


def test_synergy_no_progress_silences_a_terminal() -> None:
    out, terminal = run_on_terminal(SYNERGY_NO_PROGRESS="1")
    assert out.split() == ["False", "True", "5"]
    assert "bar" not in terminal


def test_piped_stderr_gets_no_bar_and_every_item(capfd: pytest.CaptureFixture[str]) -> None:
    assert not progress_enabled()  # pytest captures stderr: not a terminal
    assert list(progress(iter("abc"), desc="piped")) == ["a", "b", "c"]
    with counter(10, initial=4, desc="piped") as bar:
        bar.update()
        bar.update(2)
        assert bar.n == 7
    assert capfd.readouterr().err == ""


def test_a_disabled_bar_passes_items_through_lazily() -> None:
    seen: list[int] = []

    def items() -> Iterator[int]:
        for i in range(3):
            seen.append(i)
            yield i

    it: Iterator[int] = progress(items(), enabled=False)
    assert seen == []
    assert next(it) == 0 and seen == [0]
