"""The compiled control step against the reference implementations (CPG, knee state machine, NGnet)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from synergy_cpg_biped.compiled import TRUNCATION, cpg_step, knee_update, ngnet_factors, ngnet_mean
from synergy_cpg_biped.cpg import CPG
from synergy_cpg_biped.features import geometry, hip_ngnet
from synergy_cpg_biped.knee import DEG, KneeStateMachine, Phase
from synergy_cpg_biped.learning import CPGLearner, LearningConfig
from synergy_cpg_biped.walker import ReferenceWalker, Walker, WalkerParams

from pipeline.learning import NGnet


def test_compiled_cpg_step_is_the_reference_bit_for_bit() -> None:
    ref, fast = CPG(), CPG()
    coef = fast.coefficients()
    rng = np.random.default_rng(0)
    for _ in range(3000):
        v = [float(x) for x in 0.8 * rng.standard_normal(4)]
        assert cpg_step(fast.s, v[0], v[1], v[2], v[3], coef, 0.002) == ref.step(v, 0.002)
    np.testing.assert_array_equal(fast.s, ref.s)


def test_compiled_knee_update_is_the_reference() -> None:
    ref, fast = KneeStateMachine(), KneeStateMachine()
    coef = fast.coefficients()
    rng = np.random.default_rng(1)
    t = 0.0
    visited = set()
    for _ in range(4000):  # hips swinging in anti-phase, feet touching down now and then
        t += 0.002
        hl, hr = 0.3 * np.sin(2 * np.pi * 2 * t), -0.3 * np.sin(2 * np.pi * 2 * t)
        cl, cr = bool(rng.random() < 0.5 * (1 + np.sin(6 * t))), bool(rng.random() < 0.5 * (1 - np.sin(6 * t)))
        ref.update(hl, hr, cl, cr, 0.002)
        knee_update(fast.phase_array, fast.filter_array, fast.contact_array, fast.touchdown_array, hl, hr, cl, cr,
                    coef, 0.002)
        assert fast.phases == ref.phases and fast.touchdowns == ref.touchdowns
        assert fast.filtered == ref.filtered
        visited.update(ref.phases)
    assert visited == set(Phase)  # every phase was exercised
    assert min(ref.touchdowns) > 10


def test_compiled_ngnet_mean_and_features_match_the_dense_net() -> None:
    net = hip_ngnet()
    centers, inv_sigma, starts, counts = geometry(net)
    rng = np.random.default_rng(2)
    W = rng.standard_normal((net.n_features, 4))
    f = np.zeros(centers.size)
    mu = np.zeros(4)
    for x in ([0.1, 1.0, -0.2, -2.0], [0.0, 0.0, 0.0, 0.0], [-1.2, 9.5, 1.1, -9.9], [30 * DEG, -3.0, 0.4, 5.0]):
        xa = np.asarray(x, dtype=float)
        bsum = np.zeros(net.n_features)
        ngnet_factors(xa, centers, inv_sigma, starts, counts, f)
        np.testing.assert_allclose(f, np.concatenate(net.factors(xa)), rtol=1e-12, atol=1e-15)
        ngnet_mean(f, starts, counts, W, mu, bsum, True)
        dense = net(xa)
        bound = net.n_features * TRUNCATION * np.abs(W).max()  # the documented truncation bound
        np.testing.assert_allclose(mu, dense @ W, rtol=0, atol=bound)
        assert np.max(np.abs(mu - dense @ W)) < 1e-7
        np.testing.assert_allclose(bsum, np.where(dense >= 1e-10, dense, 0.0), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("width", [1.0, 0.7])
def test_policy_rate_control_applies_the_mean_every_control_step(width: float) -> None:
    """With W set, an advance with a zero offset equals the per-control-step closed loop done by hand (also on
    a net of narrower Gaussians, given to the walker by ``use_features``)."""
    net = hip_ngnet(width)
    W = np.random.default_rng(3).standard_normal((net.n_features, 4)) * 0.3
    a = Walker(WalkerParams(policy_rate="control"))
    if width != 1.0:
        a.use_features(net)
    a.set_mean(W, accumulate=True)
    a.reset(v0=0.1)
    b = Walker(WalkerParams(policy_rate="learn"))
    b.reset(v0=0.1)
    feats = np.zeros(net.n_features)
    for _ in range(6):
        a.advance(np.zeros(4))
        feats[:] = 0.0
        for _ in range(b.n_ctrl):  # the action re-evaluated at every control step, held for one only
            x = b.observe()
            feats += net(x)
            b._offset[:] = net(x) @ W
            b.control_step()
            mujoco.mj_step(b.model, b.data, nstep=b.nstep)
        np.testing.assert_allclose(a.features_mean, feats / b.n_ctrl, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.data.qpos, b.data.qpos, rtol=0, atol=1e-8)


def test_set_mean_checks_its_input() -> None:
    with pytest.raises(ValueError, match="policy_rate='control'"):
        Walker().set_mean(np.zeros((9216, 4)))
    with pytest.raises(ValueError, match=r"expected float64 \(9216, 4\)"):
        Walker(WalkerParams(policy_rate="control")).set_mean(np.zeros((10, 4)))
    with pytest.raises(ValueError, match="policy_rate must be"):
        Walker(WalkerParams(policy_rate="often"))
    with pytest.raises(ValueError, match="expected an NGnet of 9216 bases, got 3"):
        Walker().use_features(NGnet([0.0], [1.0], [3]))


def test_the_learner_gives_its_basis_width_to_the_walker() -> None:
    learner = CPGLearner(Walker(WalkerParams(policy_rate="control")), params=LearningConfig(basis_width=0.7))
    np.testing.assert_allclose(learner.net.sigmas, 0.7 * hip_ngnet().sigmas, rtol=1e-12)
    np.testing.assert_allclose(learner.walker._geom[1], 1.0 / learner.net.sigmas, rtol=1e-12)


def test_walker_is_the_reference_walker_bit_for_bit() -> None:
    """Whole trials through advance, falls included: the compiled step changes no number."""
    a, b = Walker(), ReferenceWalker()
    ra, rb = np.random.default_rng(4), np.random.default_rng(4)
    for _ in range(3):
        a.reset(ra)
        b.reset(rb)
        done = False
        while not done:
            act = 0.6 * ra.standard_normal(4)
            rb.standard_normal(4)
            xa, r1, done = a.advance(act)
            xb, r2, done_b = b.advance(act)
            assert r1 == r2 and done == done_b
            np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
        assert a.touchdown_log == b.touchdown_log and a.fell == b.fell
