"""The two Gymnasium envs as a user meets them after install: registered ids (the plain id through the installed
synergy_gym.pth hook, its opt-out, the module:id form, gymnasium 0.29's entry points), render_mode="rgb_array",
observation spaces that hold every observation, gymnasium's own env checker."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from pipeline.errors import InputError
from synergy_gym import OPT_OUT_ENV

from .conftest import REPO

IDS = {"synergy/Punch-v0": {"settings": None}, "synergy/CPGBiped-v0": {}}
MODULES = {"synergy/Punch-v0": "plugins.punch.gym_env", "synergy/CPGBiped-v0": "synergy_cpg_biped.gym_env"}

MAKE = textwrap.dedent("""
    import json, sys
    import gymnasium
    import numpy as np
    {register}
    out = {{}}
    for env_id in sys.argv[1:]:
        env = gymnasium.make(env_id, render_mode="rgb_array")
        obs, _ = env.reset(seed=3)
        obs, *_ = env.step(env.action_space.sample() * 0)
        image = env.render()
        out[env_id] = {{"spec": env.spec.id, "shape": list(image.shape), "dtype": str(image.dtype),
                        "spread": float(image.std()), "in_space": bool(env.observation_space.contains(obs))}}
        env.close()
    print(json.dumps(out))
""")


def run_fresh(register: str, *ids: str) -> dict[str, Any]:
    """``MAKE`` in a new interpreter: only what the installed metadata and ``register`` provide."""
    proc = subprocess.run([sys.executable, "-c", MAKE.format(register=register), *ids], cwd=REPO,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def check_made(result: dict[str, Any], ids: list[str]) -> None:
    for env_id in ids:
        made = result[env_id]
        assert made["spec"] == env_id.split(":")[-1]
        assert made["shape"] == [240, 320, 3] and made["dtype"] == "uint8"
        assert made["spread"] > 10, f"{env_id}: the rendered image is nearly uniform (nothing drawn?)"
        assert made["in_space"]


def test_installed_entry_points_register_both_ids() -> None:
    """What gymnasium 0.26-0.29 does on import: load the "gymnasium.envs" entry points of the installed
    distributions and call them (gymnasium 1.x no longer does; see the env modules' docstrings)."""
    register = textwrap.dedent("""
        from importlib.metadata import entry_points
        for ep in entry_points(group="gymnasium.envs"):
            assert ep.name == "synergy", ep
            ep.load()()
    """)
    check_made(run_fresh(register, *IDS), list(IDS))


def test_plain_ids_work_after_install_with_no_other_import() -> None:
    """The installed synergy_gym.pth registers both ids when gymnasium is imported (gymnasium 1.x loads no entry
    points); needs the install of install.sh (pip install -e), which carries the .pth."""
    check_made(run_fresh("", *IDS), list(IDS))


def _start(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k != OPT_OUT_ENV} | env
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300,
                          check=False, env=environ)


PROBE = textwrap.dedent("""
    import json, sys
    before = set(sys.modules)
    first = type(sys.meta_path[0]).__name__
    import gymnasium
    print(json.dumps({"modules": sorted(before), "first_finder": first,
                      "watchers": [type(f).__name__ for f in sys.meta_path if type(f).__name__ == "GymnasiumWatcher"],
                      "loader": type(gymnasium.__loader__).__name__,
                      "spec_loader": type(gymnasium.__spec__.loader).__name__,
                      "ids": sorted(i for i in gymnasium.registry if i.startswith("synergy/"))}))
""")


def test_the_hook_imports_only_itself_at_start_and_leaves_once_gymnasium_is_registered() -> None:
    on, off = (_start(PROBE, **env) for env in ({}, {OPT_OUT_ENV: "1"}))
    assert on.returncode == 0 and off.returncode == 0, on.stderr + off.stderr
    assert on.stderr == "" and off.stderr == ""
    hooked, plain = json.loads(on.stdout), json.loads(off.stdout)
    assert set(hooked["modules"]) - set(plain["modules"]) == {"synergy_gym"}  # no typing, no pipeline, no numpy
    assert hooked["first_finder"] == "GymnasiumWatcher" and plain["first_finder"] != "GymnasiumWatcher"
    assert hooked["watchers"] == []  # one-shot: gone from sys.meta_path after gymnasium's import
    assert hooked["loader"] == hooked["spec_loader"] == "SourceFileLoader"  # the wrapper leaves no trace
    assert hooked["ids"] == sorted(IDS)
    assert plain["ids"] == []  # SYNERGY_NO_GYM_REGISTRATION: nothing registered, synergy_gym not even imported


def test_opting_out_leaves_the_plain_id_unknown_but_the_module_form_working() -> None:
    proc = _start("import gymnasium; gymnasium.make('synergy/Punch-v0')", **{OPT_OUT_ENV: "1"})
    assert proc.returncode == 1 and "Namespace synergy not found" in proc.stderr, proc.stderr[-2000:]
    proc = _start("import gymnasium; print(gymnasium.make('plugins.punch.gym_env:synergy/Punch-v0').spec.id)",
                  **{OPT_OUT_ENV: "1"})
    assert proc.returncode == 0 and proc.stdout.strip() == "synergy/Punch-v0", proc.stderr[-2000:]


def test_asking_whether_gymnasium_is_installed_does_not_use_the_hook_up() -> None:
    proc = _start("import importlib.util; assert importlib.util.find_spec('gymnasium') is not None\n" + PROBE)
    assert proc.returncode == 0, proc.stderr
    made = json.loads(proc.stdout)
    assert made["ids"] == sorted(IDS) and made["watchers"] == [] and made["loader"] == "SourceFileLoader"


def test_an_id_whose_distribution_is_missing_is_left_out() -> None:
    # sys.modules[name] = None is Python's own "this package is not installed" (import raises, find_spec says None)
    proc = _start("import sys; sys.modules['synergy_cpg_biped'] = None\n" + PROBE)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["ids"] == ["synergy/Punch-v0"]


def test_a_broken_hook_never_stops_the_interpreter_or_gymnasium(tmp_path: Path) -> None:
    """A synergy_gym that raises on import (here one earlier on PYTHONPATH) costs the ids, nothing else: no
    traceback at start, gymnasium imports."""
    (tmp_path / "synergy_gym").mkdir()
    (tmp_path / "synergy_gym" / "__init__.py").write_text("raise RuntimeError('broken on purpose')\n")
    proc = _start("import gymnasium; print(sorted(i for i in gymnasium.registry if i.startswith('synergy/')))",
                  PYTHONPATH=str(tmp_path))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.strip() == "[]"


def test_a_registration_that_fails_never_fails_the_import_of_gymnasium(tmp_path: Path) -> None:
    """A gymnasium whose registry cannot register (here a stand-in package earlier on PYTHONPATH, without
    ``register``) costs the ids and one warning; with warnings made errors (``-W error``) not even that: the import
    still succeeds and the watcher is gone."""
    envs = tmp_path / "gymnasium" / "envs"
    envs.mkdir(parents=True)
    (tmp_path / "gymnasium" / "__init__.py").write_text("")
    (envs / "__init__.py").write_text("")
    (envs / "registration.py").write_text("registry = {}\n")
    code = ("import sys, gymnasium; print(gymnasium.__file__); "
            "print([type(f).__name__ for f in sys.meta_path if type(f).__name__ == 'GymnasiumWatcher'])")
    warned = _start(code, PYTHONPATH=str(tmp_path))
    assert warned.returncode == 0 and warned.stdout.splitlines() == [str(tmp_path / "gymnasium" / "__init__.py"), "[]"]
    assert "synergy_gym: the synergy/* Gymnasium ids are not registered (ImportError" in warned.stderr
    environ = {k: v for k, v in os.environ.items() if k != OPT_OUT_ENV} | {"PYTHONPATH": str(tmp_path)}
    strict = subprocess.run([sys.executable, "-W", "error", "-c", code], cwd=REPO, capture_output=True, text=True,
                            timeout=300, check=False, env=environ)
    assert strict.returncode == 0 and strict.stderr == "", strict.stderr
    assert strict.stdout.splitlines() == warned.stdout.splitlines()


IDS_PROBE = "import gymnasium; print(sorted(i for i in gymnasium.registry if i.startswith('synergy/')))"
WATCHERS = "import sys; print([type(f).__name__ for f in sys.meta_path if type(f).__name__ == 'GymnasiumWatcher'])"


def test_the_hook_in_isolated_mode_without_site_and_in_a_spawned_process(tmp_path: Path) -> None:
    """``python -I`` (no user site, no PYTHON* variables) still processes site-packages: the ids are there;
    ``python -S`` processes no .pth: no watcher, synergy_gym not imported; a multiprocessing ``spawn`` child is a
    fresh interpreter and gets the hook like any other."""
    hooked = {k: v for k, v in os.environ.items() if k != OPT_OUT_ENV}
    isolated = subprocess.run([sys.executable, "-I", "-c", IDS_PROBE], cwd=tmp_path, capture_output=True, text=True,
                              timeout=300, check=False, env=hooked)
    assert isolated.returncode == 0 and isolated.stdout.strip() == str(sorted(IDS)), isolated.stderr
    bare = subprocess.run([sys.executable, "-S", "-c", WATCHERS + "; print('synergy_gym' in sys.modules)"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert bare.returncode == 0 and bare.stdout.split() == ["[]", "False"], bare.stderr
    script = tmp_path / "spawned.py"
    script.write_text(textwrap.dedent("""
        import multiprocessing as mp

        def child(queue):
            import gymnasium
            queue.put(sorted(i for i in gymnasium.registry if i.startswith("synergy/")))

        if __name__ == "__main__":
            ctx = mp.get_context("spawn")
            queue = ctx.Queue()
            proc = ctx.Process(target=child, args=(queue,))
            proc.start()
            print(queue.get(timeout=120))
            proc.join()
            print(proc.exitcode)
    """))
    spawned = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                             timeout=300, check=False, env=hooked)
    assert spawned.returncode == 0 and spawned.stdout.splitlines() == [str(sorted(IDS)), "0"], spawned.stderr


def test_without_gymnasium_installed_the_hook_changes_nothing(tmp_path: Path) -> None:
    """A venv with no gymnasium (nor anything else but this checkout's synergy_gym and its .pth): the interpreter
    starts cleanly, ``import gymnasium`` is the usual ModuleNotFoundError and ``find_spec`` says None."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True, timeout=300).stdout.strip())
    shutil.copytree(REPO / "synergy_gym", tmp_path / "src" / "synergy_gym",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (site / "src.pth").write_text(str(tmp_path / "src") + "\n")
    shutil.copy(REPO / "synergy_gym.pth", site / "synergy_gym.pth")
    code = textwrap.dedent("""
        import importlib.util, sys
        print([type(f).__name__ for f in sys.meta_path][0])
        try:
            import gymnasium
        except ModuleNotFoundError as exc:
            print(exc.name)
        print(importlib.util.find_spec("gymnasium"))
    """)
    environ = {k: v for k, v in os.environ.items() if k not in (OPT_OUT_ENV, "PYTHONPATH")}
    proc = subprocess.run([str(python), "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          check=False, env=environ)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.split() == ["GymnasiumWatcher", "gymnasium", "None"]


def test_ids_naming_their_module_need_no_import() -> None:
    ids = [f"{MODULES[i]}:{i}" for i in IDS]
    check_made(run_fresh("", *ids), ids)


def test_importing_the_env_module_registers_the_id() -> None:
    check_made(run_fresh("import plugins.punch.gym_env", "synergy/Punch-v0"), ["synergy/Punch-v0"])


@pytest.mark.parametrize("env_id", list(IDS))
def test_gymnasium_checker_finds_nothing_about_the_observations(env_id: str) -> None:
    __import__(MODULES[env_id])
    env = gymnasium.make(env_id, render_mode="rgb_array", **IDS[env_id])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    messages = [str(w.message) for w in caught]
    assert not [m for m in messages if "observation" in m.lower()], messages
    assert not [m for m in messages if "spec" in m or "render" in m.lower()], messages
    action = [m for m in messages if "action space" in m.lower()]
    if env_id == "synergy/CPGBiped-v0":  # a = any real number (eq. 3.4 squashes it): unbounded on purpose
        assert len(action) == 3 and len(messages) == 3, messages
    else:
        assert messages == [], messages
    env.close()


def test_cpg_observations_stay_in_their_bounds_through_a_fall() -> None:
    from synergy_cpg_biped.gym_env import CPGBipedEnv
    from synergy_cpg_biped.walker import WalkerParams

    env = CPGBipedEnv(WalkerParams(trial_seconds=3.0))
    rng = np.random.default_rng(0)
    fell, seen = False, []
    for episode in range(4):
        obs, _ = env.reset(seed=episode)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(rng.normal(0.0, 100.0, 4))
            assert env.observation_space.contains(obs), obs
            seen.append(np.abs(obs))
            fell |= bool(info["fell"])
            done = terminated or truncated
    assert fell, "random actions this large should make the walker fall at least once"
    assert np.max(seen) > 1.0, "the observations move (the bounds are not trivially met)"


def test_same_seed_same_episode_and_bad_render_modes() -> None:
    import synergy_cpg_biped.gym_env  # noqa: F401 (registers)

    a, b = (gymnasium.make("synergy/CPGBiped-v0") for _ in range(2))
    for env in (a, b):
        env.reset(seed=11)
    action = np.array([0.3, -0.2, 0.1, 0.0])
    assert np.array_equal(a.step(action)[0], b.step(action)[0])
    from synergy_cpg_biped.gym_env import CPGBipedEnv

    from plugins.punch.gym_env import PunchGymEnv

    with pytest.raises(InputError, match="render_mode = 'ansi'; expected None or 'rgb_array'"):
        PunchGymEnv(render_mode="ansi")
    with pytest.raises(InputError, match="CPGBipedEnv: render_mode = 'ansi'; expected None or 'rgb_array'"):
        CPGBipedEnv(render_mode="ansi")


def test_the_shared_registration_registers_once_and_frames_are_freed_by_close() -> None:
    """pipeline.gym_envs: what both env modules use for their id and their render()/close()."""
    from gymnasium.envs.registration import registry

    from pipeline.gym_envs import register_env
    from plugins.punch.gym_env import ENV_ID, PunchGymEnv

    register_env(ENV_ID, "plugins.punch.gym_env:PunchGymEnv")
    spec = registry[ENV_ID]
    register_env(ENV_ID, "elsewhere:Other")  # already there: left as it was
    assert registry[ENV_ID] is spec and spec.entry_point == "plugins.punch.gym_env:PunchGymEnv"
    env = PunchGymEnv(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first is not None and env._view._frames is not None
    env.close()
    assert env._view._frames is None
    env.close()  # a second close is harmless
    again = env.render()  # a new context after close, the same picture
    assert again is not None and np.array_equal(first, again)
    env.close()
    quiet = PunchGymEnv()
    with pytest.warns(UserWarning, match=r"PunchGymEnv.render\(\) without a render_mode"):
        assert quiet.render() is None
    assert quiet._view._frames is None
