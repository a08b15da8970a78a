"""A batch process ends without the interpreter's final garbage collections (issue #24,
:mod:`pipeline.batch.teardown`): at exit every object is in the collector's permanent generation, and the handler
is registered once however often it is asked for. Checked in fresh interpreters, at their exit; never timed (the
times are benchmarks/batch.py's ``teardown`` figures)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ..conftest import REPO

_EXIT = """
import atexit, gc, sys
from pipeline.batch import teardown

# registered first, so it runs last (atexit runs its handlers in reverse): what the final collections then see
atexit.register(lambda: print("frozen", gc.get_freeze_count(), flush=True))
cycles = [[] for _ in range(1000)]
for c in cycles:
    c.append(c)  # objects the collector tracks
for _ in range(int(sys.argv[1])):
    teardown.freeze_at_exit()
print("handlers", len(teardown._REGISTERED), flush=True)
with open(sys.argv[2], "w") as f:  # a file written at exit is still flushed and closed
    f.write("kept")
"""


@pytest.mark.parametrize("calls", [0, 1, 3])
def test_a_batch_process_exits_with_its_objects_frozen(calls: int, tmp_path: Path) -> None:
    target = tmp_path / "written.txt"
    done = subprocess.run([sys.executable, "-c", _EXIT, str(calls), str(target)], capture_output=True, text=True,
                          cwd=REPO, check=False, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = dict(line.split() for line in done.stdout.split("\n") if line)
    assert int(lines["handlers"]) == min(calls, 1)
    frozen = int(lines["frozen"])
    assert (frozen > 1000) if calls else frozen == 0
    assert target.read_text() == "kept"


_CLI = """
import sys
from pipeline.batch import teardown
from pipeline.cli import main
code = main(sys.argv[1:])
print("frozen-handler", len(teardown._REGISTERED), flush=True)
sys.exit(code)
"""


def test_synergy_batch_registers_it_even_when_it_fails_on_bad_input(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-c", _CLI, "batch", str(tmp_path / "missing"), "--config",
                           str(tmp_path / "missing.toml")], capture_output=True, text=True, cwd=REPO, check=False,
                          timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    assert "frozen-handler 1" in done.stdout
    assert "Traceback" not in done.stderr
