"""The biped model's figures, the oscillator's period against an independent integration, the knee machine."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from synergy_cpg_biped.cpg import CPG, Z_INIT_PRINTED, CPGParams, feedback, free_run, period_from_signal
from synergy_cpg_biped.knee import DEG, KneeStateMachine, Phase
from synergy_cpg_biped.model import figures, load_model


def test_model_masses_and_lengths() -> None:
    f = figures(load_model())
    assert f.body_mass == pytest.approx(1.0)
    assert f.thigh_mass == pytest.approx(0.43)
    assert f.shank_mass == pytest.approx(0.05)
    assert f.total_mass == pytest.approx(1.96)
    assert f.thigh_length == pytest.approx(0.2)
    assert f.shank_length == pytest.approx(0.2)
    assert f.hip_height == pytest.approx(0.4)
    m = load_model()
    assert m.nq == 7 and m.nu == 4 and m.nsensor == 2


def test_added_shank_mass_and_sole_radius() -> None:
    f = figures(load_model(extra_shank_mass=0.15, side="r"))
    assert f.total_mass == pytest.approx(2.11)
    g = figures(load_model(sole_radius=0.08))
    assert g.sole_radius == pytest.approx(0.08) and g.hip_height == pytest.approx(0.4)


def _reference_period(params: CPGParams) -> float:
    w = params.weights()

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:  # eq. 3.1–3.3 written out independently
        z, p = s[:4], s[4:]
        q = np.clip(z, 0.0, None)
        return np.concatenate([(-z - w @ q - params.beta * p + params.z0) / params.tau,
                               (q - p) / params.tau_prime])

    s0 = np.array([0.05, 0, 0, 0, 0, 0, 0, 0], dtype=float)
    t = np.arange(0.0, 20.0, 0.0005)
    sol = solve_ivp(rhs, (0.0, 20.0), s0, t_eval=t, rtol=1e-9, atol=1e-11, max_step=0.002)
    q = np.clip(sol.y[:4], 0.0, None)
    return period_from_signal(sol.t, q[1] - q[0])


@pytest.mark.parametrize("factor", [1.0, 0.75])
def test_oscillator_period_matches_independent_integration(factor: float) -> None:
    params = CPGParams().scaled(factor_tau=factor)
    t, y = free_run(params, duration=20.0, dt=0.001)
    ours_l, ours_r = period_from_signal(t, y[:, 0]), period_from_signal(t, y[:, 1])
    ref = _reference_period(params)
    assert ours_l == pytest.approx(ref, rel=0.01) and ours_r == pytest.approx(ref, rel=0.01)
    if factor == 1.0:
        assert ref == pytest.approx(1.368, abs=0.01)  # ch. 3.5.2 parameters: period ≈ 1.37 s
    # the two hips run in anti-phase (w_13 = w_24 inhibition): their correlation is strongly negative
    assert np.corrcoef(y[5000:, 0], y[5000:, 1])[0, 1] < -0.9


def test_printed_initial_state_needs_feedback_to_oscillate() -> None:
    cpg = CPG(CPGParams(z_init=Z_INIT_PRINTED))  # z1 = z2 = 0.05: symmetric pairs, with v = 0 the targets stay 0
    out = [cpg.step([0.0] * 4, 0.002) for _ in range(2000)]
    assert np.max(np.abs(out)) < 1e-12
    cpg.reset()
    out = [cpg.step([0.3, 0.0, 0.0, 0.3], 0.002) for _ in range(2000)]
    assert np.ptp(np.asarray(out)[:, 0]) > 0.2


def test_default_initial_state_oscillates_with_the_initial_posture() -> None:
    cpg = CPG()  # z2 = z3 = 0.05: left flexor, right extensor — left target forward, right back (posture of 3.5.3)
    out = np.asarray([cpg.step([0.0] * 4, 0.002) for _ in range(3000)])
    assert out[10, 0] > 0.0 > out[10, 1]
    assert np.ptp(out[:, 0]) > 0.4 and np.ptp(out[:, 1]) > 0.4  # ±0.25 rad hip targets, no feedback needed


def test_feedback_saturates() -> None:
    v = feedback([0.0, 1.0, -1e6, 1e6], 0.5)
    assert v[0] == 0.0 and 0 < v[1] < 0.5 and v[2] == pytest.approx(-0.5, abs=1e-6) and v[3] < 0.5


def test_knee_state_machine_transitions() -> None:
    km = KneeStateMachine()
    km.reset((Phase.SWING, Phase.PUSH), contacts=(False, True))
    km.update(5.5 * DEG, -5.5 * DEG, False, True, 0.002)
    assert km.phases == [Phase.SWING, Phase.PUSH]
    km.update(5.5 * DEG, -5.5 * DEG, True, True, 0.002)  # left touches down; right is behind → lifts
    assert km.phases == [Phase.STANCE, Phase.LIFT]
    km.update(2.0 * DEG, -2.0 * DEG, True, False, 0.002)  # Δ_l < b → push; Δ_r > −b → swing
    assert km.phases == [Phase.PUSH, Phase.SWING]
    km.update(-6.0 * DEG, 6.0 * DEG, True, True, 0.002)  # right touches down, left behind → left lifts
    assert km.phases == [Phase.LIFT, Phase.STANCE]
    assert km.touchdowns == [1, 1]
    # filtered targets (τ = 0.03 s) move to θ_1 (left, lifting) and θ_3 (right, early stance: Δ_r > b)
    for _ in range(100):
        tl, tr = km.update(-12.0 * DEG, 12.0 * DEG, False, True, 0.002)
    assert tl == pytest.approx(32.0 * DEG, abs=0.01) and tr == pytest.approx(15.0 * DEG, abs=0.01)
