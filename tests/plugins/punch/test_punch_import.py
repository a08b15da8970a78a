"""Importing the punch plugin (what listing the plugins does, issue #20) stays light: the options are in
plugins/punch/options.py; the task, controller, scene and training (MuJoCo, Pinocchio, SciPy) load only when a
learner or executor runs. Counted in a fresh interpreter, never timed."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("mujoco", "pinocchio", "scipy", "matplotlib", "sklearn")
PROBE = ("import sys\nimport {module}\nprint(','.join(sorted({{m.split('.')[0] for m in sys.modules}} & "
         "set(sys.argv[1:]))))\n")


def _heavy_after_import(module: str) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", PROBE.format(module=module), *HEAVY], capture_output=True,
                          text=True, check=True)
    return [name for name in proc.stdout.strip().split(",") if name]


def test_importing_the_plugin_pulls_no_simulator_solver_or_plotting_library():
    assert _heavy_after_import("plugins.punch") == []
    assert _heavy_after_import("plugins.punch.options") == []


def test_the_probe_sees_the_heavy_modules_the_task_imports():
    assert {"mujoco", "pinocchio"} <= set(_heavy_after_import("plugins.punch.env"))


def test_the_options_read_from_the_light_module_are_the_ones_the_learner_uses():
    from plugins.punch import PunchLearnerConfig
    from plugins.punch.options import PunchEnvConfig

    cfg = PunchLearnerConfig()
    assert type(cfg.env) is PunchEnvConfig
    assert cfg.env.ball.gap > 0 and cfg.env.motion.reference(cfg.env.motion.start)[0] == cfg.env.motion.bias
