"""Issue #24: one contact read per physics state gives what the per-contact loops of Simulation give, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from plugins.punch.contact_pass import ContactPass, _numpy_sum
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import PunchEnvConfig


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


@pytest.mark.parametrize(("speed", "ending"), [(0.0, "none"), (-0.08, "jumped")])
def test_every_read_of_an_episode_equals_touching_ball_touched_and_zmp(robot, speed, ending):
    """Checked after every block of physics steps: standing and hitting the ball (0), rocking onto one sole and
    leaving the ground (-0.08)."""
    env = PunchEnv(robot, PunchEnvConfig(com_control="zmp"))
    reader = ContactPass(env.sim)
    seen = {"touched": 0, "single": 0, "none": 0}
    step = env.sim.step

    def checked(*args, **kwargs):
        step(*args, **kwargs)
        got = _checked(env.sim, reader)
        seen["touched"] += got.ball_touched
        seen["single"] += got.left != got.right
        seen["none"] += not (got.left or got.right)

    env.sim.step = checked
    run_episode(env, lambda x: speed)
    if ending == "none":
        assert not (env.fell or env.jumped) and seen["touched"] > 0  # the punch hit the ball
    else:
        assert env.jumped and seen["single"] > 0 and seen["none"] > 0


def test_reads_of_bodies_lying_on_the_ground_equal_the_loops(robot):
    """Seeded postures pushed into the ground: other geoms than the soles touch it (a fall), in every mix."""
    env = PunchEnv(robot, PunchEnvConfig())
    reader = ContactPass(env.sim)
    rng = np.random.default_rng(5)
    others = 0
    for _ in range(40):
        q = robot.random_q(rng)
        q[2] = rng.uniform(0.02, 0.25)
        env.sim.reset(q)
        others += _checked(env.sim, reader).other
    assert 0 < others < 40


def _checked(sim, reader):
    got = reader.read()
    assert (got.left, got.right, got.other) == sim.touching()
    assert got.ball_touched == sim.ball_touched()
    assert np.array_equal(got.zmp, sim.zmp(), equal_nan=True)
    assert np.isnan(reader.read(zmp=False).zmp).all()
    return got


def test_without_contacts_nothing_touches_and_there_is_no_zmp(robot):
    env = PunchEnv(robot, PunchEnvConfig())
    env.reset()
    q = np.array(env.q0)
    q[2] += 0.5  # lifted off the ground
    env.sim.reset(q)
    got = ContactPass(env.sim).read()
    assert env.sim.data.ncon == 0
    assert (got.left, got.right, got.other, got.ball_touched) == (False, False, False, False)
    assert np.isnan(got.zmp).all() and np.isnan(env.sim.zmp()).all()


def test_the_compiled_sum_adds_in_numpy_s_order():
    """Sequential below 8 terms, pairwise with 8 partial sums up to 128, halved beyond: bit for bit ``a.sum()``."""
    rng = np.random.default_rng(9)
    for n in [*range(0, 40), 127, 128, 129, 300]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)
        assert _numpy_sum(a, n) == a.sum(), n
