"""Start-up of the ``synergy`` command: CPU and wall seconds of ``--help``, ``plugins`` and ``plugins riley``.

Each command is run as a fresh process (``python -m pipeline.cli ...``, what the ``synergy`` script runs) a few
times; the best run is reported, beside a bare ``python -c pass`` on the same machine in the same run (the
interpreter's own start-up, which no change here can remove). The heavy libraries each command imported are
listed too: the goal (issue #20) is that listing commands import none of SciPy, scikit-learn, Dask, MuJoCo,
Pinocchio, Matplotlib, Numba or rosbags. ``python -m benchmarks.cli_startup`` prints the rows as JSON lines.

Two columns: ``cpu_s`` runs the commands in this environment as it is; ``cpu_s_bytecode_cached`` runs them with
bytecode caches for the checkout's modules (``PYTHONPYCACHEPREFIX`` in a temporary folder, written by one warm-up
run; ``PYTHONDONTWRITEBYTECODE`` dropped), as an installation where Python may write ``__pycache__`` (or a wheel
install, which pip byte-compiles) starts. Where the environment forbids writing bytecode
(``PYTHONDONTWRITEBYTECODE=1``, ``dont_write_bytecode`` in the row), every command compiles the checkout's
modules from source each time, which ``cpu_s`` then includes. The last row is what ``synergy_gym.pth`` adds to
every interpreter start (``gymnasium`` never imported): the median time of importing ``synergy_gym`` and installing
its watcher, in both bytecode modes.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any

from pipeline.versions import results_line

COMMANDS: dict[str, list[str]] = {
    "python -c pass": ["-c", "pass"],
    "synergy --help": ["-m", "pipeline.cli", "--help"],
    "synergy plugins": ["-m", "pipeline.cli", "plugins"],
    "synergy plugins riley": ["-m", "pipeline.cli", "plugins", "riley"],
}
GOALS_S = {"synergy --help": 0.3, "synergy plugins": 1.0}
"""Issue #20's goals, in CPU seconds on the development machine."""
HEAVY = ("scipy", "sklearn", "dask", "mujoco", "pinocchio", "matplotlib", "numba", "numpy", "tqdm", "rosbags")
REPEAT = 3

_PROBE = ("import runpy, sys\nsys.argv = ['synergy', *sys.argv[1:]]\ntry:\n    runpy.run_module('pipeline.cli', "
          "run_name='__main__')\nexcept SystemExit:\n    pass\nheavy = {m.split('.')[0] for m in sys.modules} & "
          "set(sys.argv_heavy)\nprint('HEAVY=' + ','.join(sorted(heavy)), file=sys.stderr)\n")


_HOOK_PROBE = """
import sys, time
def once():
    sys.meta_path[:] = [f for f in sys.meta_path if type(f).__name__ != "GymnasiumWatcher"]
    sys.modules.pop("synergy_gym", None)
    start = time.perf_counter()
    import synergy_gym
    synergy_gym.install()
    return time.perf_counter() - start
once()
times = sorted(once() for _ in range(300))
print(1e3 * times[len(times) // 2])
"""


def _time_once(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one child process running ``python args`` in ``env``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], capture_output=True, check=False, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall


def heavy_imports(args: list[str]) -> list[str]:
    """The heavy top-level packages a ``pipeline.cli`` command line imports (its arguments after the module)."""
    probe = _PROBE.replace("set(sys.argv_heavy)", repr(set(HEAVY)))
    proc = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, check=False)
    line = next((x for x in proc.stderr.splitlines() if x.startswith("HEAVY=")), "HEAVY=")
    return [m for m in line.removeprefix("HEAVY=").split(",") if m]


def _best(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """The least CPU and wall seconds of ``REPEAT`` runs."""
    runs = [_time_once(args, env) for _ in range(REPEAT)]
    return min(r[0] for r in runs), min(r[1] for r in runs)


def gym_hook_ms(env: dict[str, str]) -> float:
    """Median milliseconds of what ``synergy_gym.pth`` does at interpreter start (import ``synergy_gym`` and
    :func:`synergy_gym.install`), repeated in one child process in ``env``."""
    proc = subprocess.run([sys.executable, "-c", _HOOK_PROBE], capture_output=True, text=True, check=True, env=env)
    return float(proc.stdout.strip())


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    env = {**os.environ, "SYNERGY_NO_PROGRESS": "1"}
    with tempfile.TemporaryDirectory(prefix="synergy-pycache-") as cache:
        cached = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"} | {"PYTHONPYCACHEPREFIX": cache}
        for args in COMMANDS.values():
            _time_once(args, cached)  # warm-up: writes the bytecode caches
        timings = {name: (_best(args, env), _best(args, cached)) for name, args in COMMANDS.items()}
        hook = gym_hook_ms(env), gym_hook_ms(cached)
    for name, args in COMMANDS.items():
        (cpu, wall), (cpu_cached, wall_cached) = timings[name]
        row: dict[str, Any] = {"benchmark": "cli_startup", "command": name, "cpu_s": round(cpu, 3),
                               "wall_s": round(wall, 3), "cpu_s_bytecode_cached": round(cpu_cached, 3),
                               "wall_s_bytecode_cached": round(wall_cached, 3), "repeat": REPEAT,
                               "dont_write_bytecode": bool(env.get("PYTHONDONTWRITEBYTECODE")),
                               "load_1min": round(os.getloadavg()[0], 2)}
        if args[:2] == ["-m", "pipeline.cli"]:
            row["heavy_imports"] = heavy_imports(args[2:])
        if name in GOALS_S:
            row["goal_cpu_s"] = GOALS_S[name]
        rows.append(row)
    rows.append({"benchmark": "cli_startup", "command": "synergy_gym.pth at interpreter start (import + install)",
                 "hook_ms_median": round(hook[0], 3), "hook_ms_median_bytecode_cached": round(hook[1], 3),
                 "repeat": 300, "load_1min": round(os.getloadavg()[0], 2)})
    return rows


if __name__ == "__main__":
    for result in run():
        print(results_line(result), flush=True)
