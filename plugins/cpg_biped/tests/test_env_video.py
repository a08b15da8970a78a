"""The Gymnasium env runs the same trial as the walker; a short gait video renders (offscreen OpenGL, installed by
the README's install command)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from synergy_cpg_biped.walker import Walker, WalkerParams


def test_env_matches_walker_and_is_seeded() -> None:
    from synergy_cpg_biped.gym_env import CPGBipedEnv

    env = CPGBipedEnv(WalkerParams(trial_seconds=2.0))
    x, info = env.reset(seed=3)
    v0 = info["v0"]
    assert env.observation_space.contains(x) and 0.05 <= v0 <= 0.2
    w = Walker(WalkerParams(trial_seconds=2.0))
    y = w.reset(v0=v0)
    np.testing.assert_array_equal(x, y)
    total, steps, terminated, truncated = 0.0, 0, False, False
    while not (terminated or truncated):
        x, r, terminated, truncated, info = env.step(np.zeros(4))
        y, r2, _ = w.advance(np.zeros(4))
        assert r == r2
        total, steps = total + r, steps + 1
    np.testing.assert_array_equal(x, y)
    assert terminated == info["fell"] and terminated != truncated
    _, info2 = env.reset(seed=3)
    assert info2["v0"] == v0 and env.reset(seed=4)[1]["v0"] != v0


def test_gait_video(tmp_path: Path) -> None:
    from pipeline.render import ENABLE_HINT, rendering_available

    if not rendering_available():  # fail, not skip: a skip would hide the missing video feature
        pytest.fail(f"offscreen MuJoCo rendering is unavailable, so the gait video cannot be tested. {ENABLE_HINT}")
    policy = tmp_path / "zero.npz"
    np.savez(policy, theta=np.zeros(9216 * 4 + 4))
    out = tmp_path / "walk.mp4"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "synergy_cpg_biped.video", str(policy), str(out), "1.0"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.exists() and out.stat().st_size > 1000 and "frames" in proc.stdout
