"""Punch controller cost (issue #24): one learner episode (no recording) against bare ``mj_step``, and where it goes.

Run ``python -m benchmarks.punch_controller`` (both ``com_control`` settings, about a minute) or
``python -m benchmarks.punch_controller zmp`` (one); a number among the arguments is ``repeat`` (default 5; more
on a loaded machine). Per setting it prints one JSON line:

* ``episode_cpu_s`` / ``bare_cpu_s``: process CPU time of the learner's episode (action 0, the default 4.2 s at
  0.5 ms physics) and of bare ``mj_step`` of the same scene for the same number of steps from the same start, each
  the best of ``repeat``, measured alternately so that a change in load hits both; ``ratio`` is their quotient
  (issue #24's targets: ≤ 2 with the filter, ≤ 2.5 with the ZMP loop); ``load_1min`` says how loaded the machine was.
* ``episode_physics_cpu_s``: the ``mj_step`` calls inside a learner episode alone (timed per call in separate
  episodes, best of ``repeat // 2``), and ``episode_physics_vs_bare`` their ratio to ``bare_cpu_s``: the physics of
  the controlled episode (the punch, the ball's contacts, changing targets) costs more than standing still, so
  this is the floor of ``ratio``; the rest is the controller and the environment.
* ``share``: a cProfile pass over one more episode, the fraction of the episode's profiled time in each part
  (physics, the controller's step and within it the Pinocchio pass, the contact read after each block of physics
  steps (sole contacts, ball contact and, with the ZMP loop, the measured ZMP), the ZMP loop and the rest).
  cProfile inflates the Python-heavy parts, so the shares say where to look, the ratio is the figure.

Pin one core for the per-core figure, e.g. ``taskset -c 0``; BLAS threads are limited to one before numpy loads.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cProfile
import json
import pstats
import sys
import time
from typing import Any, Literal

import mujoco

from pipeline.robot import load_robot
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import PunchEnvConfig

PARTS = {  # share name -> (file suffix, function name) of the profiled functions, cumulative time
    "physics_mj_step": ("~", "<built-in method mujoco._functions.mj_step>"),
    "controller_step": ("controller.py", "step"),
    "kinematics_update": ("kinematics.py", "update"),
    "contacts": ("contact_pass.py", "read"),
    "zmp_loop_step": ("com_loop.py", "step"),
}


def _shares(env: PunchEnv) -> dict[str, float]:
    prof = cProfile.Profile()
    prof.enable()
    run_episode(env, lambda x: 0.0)
    prof.disable()
    stats: Any = getattr(pstats.Stats(prof), "stats")  # noqa: B009 (typeshed lacks the attribute)
    total = max(ct for (_, _, name), (_, _, _, ct, _) in stats.items() if name == "run_episode")
    out: dict[str, float] = {}
    for part, (suffix, func) in PARTS.items():
        out[part] = round(sum(ct for (path, _, name), (_, _, _, ct, _) in stats.items()
                              if name == func and path.endswith(suffix)) / total, 3)
    out["rest"] = round(1.0 - out["physics_mj_step"] - out["controller_step"] - out["contacts"]
                        - out["zmp_loop_step"], 3)
    return out


def _physics_cpu(env: PunchEnv) -> float:
    """Process CPU time [s] of the ``mj_step`` calls (``sim.step``) inside one learner episode (action 0)."""
    spent = [0.0]
    step = env.sim.step

    def timed(targets: Any = None, n: int = 1) -> None:
        cpu = time.process_time()
        step(targets, n)
        spent[0] += time.process_time() - cpu

    env.sim.step = timed  # type: ignore[method-assign]
    try:
        run_episode(env, lambda x: 0.0)
    finally:
        del env.sim.step
    return spent[0]


def measure(com_control: Literal["filter", "zmp"], repeat: int = 5) -> dict[str, Any]:
    """The JSON row of one ``com_control`` setting (module docstring)."""
    env = PunchEnv(load_robot("hoap2"), PunchEnvConfig(com_control=com_control))
    ret = run_episode(env, lambda x: 0.0)  # warm-up, and the figures that must not change
    momentum = env.ball_momentum
    steps = round(env.settings.duration / env.settings.physics_dt)
    episode, bare = float("inf"), float("inf")
    for _ in range(repeat):
        cpu = time.process_time()
        run_episode(env, lambda x: 0.0)
        episode = min(episode, time.process_time() - cpu)
        env.sim.reset(env.q0)
        cpu = time.process_time()
        mujoco.mj_step(env.sim.model, env.sim.data, nstep=steps)
        bare = min(bare, time.process_time() - cpu)
    physics = min(_physics_cpu(env) for _ in range(max(1, repeat // 2)))
    return {"benchmark": "punch_controller", "com_control": com_control, "physics_dt_s": env.settings.physics_dt,
            "load_1min": round(os.getloadavg()[0], 2), "episode_cpu_s": round(episode, 4),
            "bare_cpu_s": round(bare, 4), "ratio": round(episode / bare, 3),
            "episode_physics_cpu_s": round(physics, 4), "episode_physics_vs_bare": round(physics / bare, 3),
            "target": 2.0 if com_control == "filter" else 2.5, "share": _shares(env),
            "return": ret, "ball_momentum_kg_m_s": momentum}


def main(argv: list[str]) -> None:
    modes: list[Literal["filter", "zmp"]] = ["filter", "zmp"]
    chosen = [m for m in modes if m in argv[1:]] or modes
    repeat = next((int(a) for a in argv[1:] if a.isdigit()), 5)
    for mode in chosen:
        print(json.dumps(measure(mode, repeat)), flush=True)


if __name__ == "__main__":
    main(sys.argv)
