"""Gait analysis: the control-step stepper is the walker's closed loop; analysis errors name their cause; variants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synergy_cpg_biped.analysis import Stepper, restore, return_map, snapshot, step_length_map, walk
from synergy_cpg_biped.model import load_model
from synergy_cpg_biped.walker import Walker


def _linear_policy(x: np.ndarray) -> np.ndarray:
    k = np.array([[0.0, 0.0, 0.5, 0.0], [0.0, 0.0, -0.5, 0.0], [0.5, 0.0, 0.0, 0.0], [-0.5, 0.0, 0.0, 0.0]])
    out: np.ndarray = k @ x
    return out


def test_stepper_is_the_walkers_closed_loop() -> None:
    a, b = Walker(), Walker()
    a.reset(v0=0.1)
    b.reset(v0=0.1)
    st = Stepper(b, _linear_policy)
    x = a.observe()
    for _ in range(12):  # 0.6 s, several foot contacts
        x, _, _ = a.advance(_linear_policy(x))
        for _ in range(b.n_ctrl):
            st.step()
    np.testing.assert_allclose(b.data.qpos, a.data.qpos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.cpg.state(), a.cpg.state(), rtol=0, atol=1e-12)


def test_snapshot_restore_replays_exactly() -> None:
    w = Walker()
    x = w.reset(v0=0.1)
    for _ in range(5):
        x, _, _ = w.advance(_linear_policy(x))
    s = snapshot(w)
    runs = []
    for _ in range(2):
        restore(w, s)
        x = w.observe()
        for _ in range(6):
            x, _, _ = w.advance(_linear_policy(x))
        runs.append(w.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_analysis_of_a_falling_controller_says_so() -> None:
    zero = lambda x: np.zeros(4)  # noqa: E731 — without feedback the robot falls after a few steps
    with pytest.raises(RuntimeError, match="the gait fell before stride"):
        return_map(Walker(), zero, samples=5)
    with pytest.raises(RuntimeError, match="step pairs from 2 walks; the gait falls"):
        step_length_map(Walker(), zero, walks=2, seconds=3.0)
    res = walk(Walker(), zero, seconds=5.0)
    assert res.fell and res.seconds < 5.0


def test_slope_and_seesaw_variants() -> None:
    m = load_model(slope_deg=2.0)
    assert m.opt.gravity[0] == pytest.approx(-9.81 * math.sin(math.radians(2.0)))
    s = load_model(seesaw=(1.0, 1.0, 0.01))
    assert s.nq == 8 and s.joint("seesaw").qposadr[0] == 7  # the robot's own coordinates keep their indices
    assert s.jnt_range[s.joint("seesaw").id][1] == pytest.approx(math.asin(0.02), rel=1e-5)
    w = Walker(model=s)
    w.reset(v0=0.1)
    assert w.observe().shape == (4,)
    assert load_model(boom_mass=0.0).dof_armature[0] == pytest.approx(0.0002)
    assert load_model().dof_armature[0] == pytest.approx(3.0002)


def test_printed_return_map_of_a_falling_controller_says_so() -> None:
    from synergy_cpg_biped.analysis import printed_return_map

    with pytest.raises(RuntimeError, match="walks reached the 6th step"):
        printed_return_map(Walker(), lambda x: np.zeros(4), walks=2)


def test_perturbation_decay_of_a_falling_controller_says_so() -> None:
    from synergy_cpg_biped.analysis import perturbation_decay

    with pytest.raises(RuntimeError, match="the gait fell before stride"):
        perturbation_decay(Walker(), lambda x: np.zeros(4), samples=2)


def test_lyapunov_exponents_of_known_maps() -> None:
    from synergy_cpg_biped.analysis import lyapunov_exponents

    A = np.array([[0.9, 5.0], [0.0, 0.5]])  # non-normal: the exponents are log |eigenvalues|, not its singular values
    lin = lyapunov_exponents(lambda x, commit: A @ x, np.array([1.0, 1.0]), 2000, eps=1e-6)
    np.testing.assert_allclose(lin, np.log([0.9, 0.5]), atol=0.005)
    assert np.log(np.linalg.svd(A, compute_uv=False)[0]) > 1.0  # far from the answer

    def henon(x: np.ndarray, commit: bool) -> np.ndarray:
        return np.array([1.0 - 1.4 * x[0] ** 2 + x[1], 0.3 * x[0]])

    x = np.array([0.1, 0.1])
    for _ in range(100):
        x = henon(x, True)
    exps = lyapunov_exponents(henon, x, 20000, eps=1e-7)
    assert exps[0] == pytest.approx(0.4192, abs=0.005)  # the Hénon attractor's largest exponent (a = 1.4, b = 0.3)
    assert exps.sum() == pytest.approx(math.log(0.3), abs=1e-6)  # |det J| = b everywhere


def test_lyapunov_spectrum_of_a_falling_controller_says_so() -> None:
    from synergy_cpg_biped.analysis import lyapunov_spectrum

    with pytest.raises(RuntimeError, match="the gait fell before stride"):
        lyapunov_spectrum(Walker(), lambda x: np.zeros(4), learning_steps=2)


def test_return_map_section_states_lie_on_the_section() -> None:
    """The interpolated crossing puts θ_hip^r exactly on the section; under policy rate "learn" the map says it
    is not autonomous (it carries the held action and the hold clock)."""
    from synergy_cpg_biped.analysis import SECTION_ANGLE

    w = Walker()
    w.reset(v0=0.15)
    st = Stepper(w, lambda x: np.zeros(4))
    x = st.to_section()
    assert x is not None and x.shape == (28,) and x[4] == pytest.approx(SECTION_ANGLE, abs=1e-12)
    assert not st.autonomous
