"""``python -m benchmarks [NAME ...]`` (or ``synergy bench``): print each figure as a line of JSON (with the
library versions it was measured with, :func:`pipeline.versions.results_line`)."""

from __future__ import annotations

import argparse
import importlib
import platform
import sys
from collections.abc import Sequence

from pipeline.versions import results_line

BENCHMARKS = ("kinematics", "simulation", "balance", "ingest", "retarget", "learning_mdp", "learning_ik", "batch",
              "punch", "cpg_biped", "playback", "cli_startup")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("names", nargs="*", help=f"any of {', '.join(BENCHMARKS)} (default: all)")
    parser.add_argument("--json", action="store_true", help="(always JSON lines; accepted for symmetry)")
    args = parser.parse_args(argv)
    names = args.names or list(BENCHMARKS)
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        parser.error(f"unknown benchmarks {unknown}; choose from {', '.join(BENCHMARKS)}")
    print(results_line({"benchmark": "machine", "python": platform.python_version(),
                        "machine": platform.machine(), "processor": platform.processor()}), flush=True)
    for name in names:
        module = importlib.import_module(f"benchmarks.{name}")
        for row in module.run():
            print(results_line(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
