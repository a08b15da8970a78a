"""Issue #24: the compiled weighted-mode joint rates equal the NumPy/LAPACK path, and decline where it must decide.

The compiled call does the same maths in another order of operations, so the two agree to rounding (the rates to
~1e-14 relative here), not bit for bit; where the base Jacobian is singular or the normal equations are not
positive definite or are ill-conditioned it returns False, and the controller takes the LAPACK path (with its SVD).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot import load_robot
from plugins.punch.compiled_rates import weighted_rates
from plugins.punch.controller import PunchController
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import ControlConfig, PunchEnvConfig, PunchMotionConfig


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


@pytest.mark.parametrize("settings", [ControlConfig(), ControlConfig(damping=0.0, com_arm_cost=3.0),
                                      ControlConfig(damping=0.05, arm_body_cost=10.0)])
def test_the_compiled_rates_equal_the_lapack_path_at_seeded_postures(robot, settings):
    q0 = PunchEnv(robot, PunchEnvConfig()).q0
    ctrl = PunchController(robot, settings, PunchMotionConfig())
    rng = np.random.default_rng(8)
    rounded_apart = 0
    for _ in range(10):
        q = np.array(q0)
        q[7:] += 0.1 * rng.standard_normal(robot.n)
        ctrl.reset(q)
        ctrl.com_ref = ctrl.com_ref + 0.01 * rng.standard_normal(3)
        t, speed = rng.uniform(0.0, 4.2), rng.uniform(-0.1, 0.1)
        qd, v = ctrl.joint_rates(t, speed)
        want_qd, want_v = ctrl.lapack_rates(t, speed)
        assert np.allclose(v, want_v, rtol=0, atol=1e-12 * np.abs(want_v).max())
        assert np.array_equal(qd, v[6:]) and np.array_equal(want_qd, want_v[6:])
        assert np.abs(want_qd).max() > 1e-3  # the rates are not trivially zero
        rounded_apart += not np.array_equal(v, want_v)
    assert rounded_apart > 0  # the paths round differently: equal everywhere, the compiled call was never taken


def _inputs(robot):
    """The kernel's arguments at the ready pose: (support, stack, hand, com_vel, hand_vel, com_inv_w, arm_inv_w)."""
    ctrl = PunchController(robot, ControlConfig(), PunchMotionConfig())
    ctrl.reset(PunchEnv(robot, PunchEnvConfig()).q0)
    kin = ctrl._kin
    kin.update(ctrl.q)
    return [np.array(kin.j_support), np.array(kin.j_stack), np.array(kin.j_hand), np.array([0.01, -0.02, 0.0]),
            np.array([0.1, 0.0, 0.01]), ctrl._com_inv_w, ctrl._arm_inv_w]


def test_the_kernel_declines_a_singular_base_or_singular_or_ill_conditioned_normal_equations(robot):
    args = _inputs(robot)
    v = np.empty(robot.nv)
    assert weighted_rates(*args, 1e-4, v)
    singular = list(args)
    singular[0] = np.array(args[0])
    singular[0][:, :6] = 0.0  # the support sole does not move with the base
    assert not weighted_rates(*singular, 1e-4, v)
    still = list(args)
    still[2] = np.zeros_like(args[2])  # a hand that no joint moves: J̃ = 0
    assert not weighted_rates(*still, 0.0, v)  # undamped: singular normal equations
    assert weighted_rates(*still, 1e-4, v)  # damped: λ² I, well-conditioned
    assert np.allclose(v[6:] @ still[2].T, 0.0)
    ill = list(args)
    ill[2] = np.array(args[2])
    ill[2][2] = ill[2][1] * (1.0 + 1e-7)  # two hand rows all but parallel: cond² ≈ 1e14 > GRAM_MAX_COND
    assert not weighted_rates(*ill, 0.0, v)


class _LapackController(PunchController):
    """The controller on its NumPy/LAPACK path at every step (the path before the compiled call): the reference."""

    def joint_rates(self, t, speed):
        self._kin.update(self.q)
        return self.lapack_rates(t, speed)


def _history(env, speed):
    """(qpos after every block of physics steps (T, nq), return, ball momentum) of one episode at a constant speed."""
    rows = []
    step = env.sim.step

    def recorded(*args, **kwargs):
        step(*args, **kwargs)
        rows.append(np.array(env.sim.data.qpos))

    env.sim.step = recorded
    ret = run_episode(env, lambda x: speed)
    return np.array(rows), ret, env.ball_momentum


@pytest.mark.parametrize("speed", [0.0, 0.02, 0.05])
def test_a_whole_episode_stays_within_rounding_of_the_lapack_path(robot, speed):
    """The ZMP loop (default), standing (0), leaning while punching (0.02) and falling (0.05): same length, qpos
    within 1e-10 (measured: ≤ 3e-13), the same return and momentum to 1e-9 relative."""
    cfg = PunchEnvConfig()
    fast = PunchEnv(robot, cfg)
    ref = PunchEnv(robot, cfg)
    ref.controller = _LapackController(robot, cfg.control, cfg.motion)
    got, want = _history(fast, speed), _history(ref, speed)
    assert got[0].shape == want[0].shape and (fast.fell, fast.jumped) == (ref.fell, ref.jumped)
    assert np.abs(got[0] - want[0]).max() < 1e-10
    assert got[1] == pytest.approx(want[1], rel=1e-9, abs=1e-12)
    assert got[2] == pytest.approx(want[2], rel=1e-9, abs=1e-12)
