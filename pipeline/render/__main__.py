"""``python -m pipeline.render``: the child process that probes a backend or renders a saved job."""

from __future__ import annotations

import sys
from pathlib import Path

from pipeline.render.backend import BACKENDS
from pipeline.render.job import Job, run_job
from pipeline.render.renderer import try_render


def main(argv: list[str]) -> int:
    """``--probe BACKEND`` (exit 0 if a frame renders) or ``--job FOLDER BACKEND`` (render a saved job)."""
    if len(argv) == 2 and argv[0] == "--probe" and argv[1] in BACKENDS:
        error = try_render(argv[1])
        if error is not None:
            print(error, file=sys.stderr)
            return 3
        return 0
    if len(argv) == 3 and argv[0] == "--job" and argv[2] in BACKENDS:
        run_job(Job.load(Path(argv[1])), argv[2])
        return 0
    print("usage: python -m pipeline.render (--probe BACKEND | --job FOLDER BACKEND)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
