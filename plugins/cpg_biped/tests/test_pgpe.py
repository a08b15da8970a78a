"""The compact feedback, the PGPE learner and its plugin default; the touch-down return map's section."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker, feedback_of, gains
from synergy_cpg_biped.learning import SUCCESS_RUN, trials_to_streak
from synergy_cpg_biped.pgpe import PGPEConfig, PGPELearner
from synergy_cpg_biped.touchdown_map import SECTION_CLEARANCE, _TouchdownStepper
from synergy_cpg_biped.walker import Walker, WalkerParams

from pipeline.cli import main


def test_feedback_is_mirror_symmetric_in_the_legs() -> None:
    """Swapping the legs' halves of x swaps the neuron pairs' feedback (1 ↔ 3, 2 ↔ 4), for any parameters."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta, x = rng.standard_normal(N_PARAMS), rng.standard_normal(4)
        a, a_swapped = feedback_of(theta, x), feedback_of(theta, np.r_[x[2:], x[:2]])
        np.testing.assert_allclose(a_swapped, np.r_[a[2:], a[:2]], rtol=1e-12, atol=1e-12)
    K, b = gains(np.zeros(N_PARAMS))
    assert not K.any() and not b.any()
    with pytest.raises(ValueError, match="expected 10"):
        gains(np.zeros(3))


def test_zero_feedback_walker_is_the_walker_without_feedback() -> None:
    """θ = 0: the same trial as the NGnet walker with a zero action, bit for bit (the same CPG and knees)."""
    plain, fb = Walker(WalkerParams(trial_seconds=3.0)), FeedbackWalker(WalkerParams(trial_seconds=3.0))
    for w in (plain, fb):
        w.reset(v0=0.12)
    done = False
    while not done:
        x1, r1, done = plain.advance(np.zeros(4))
        x2, r2, _ = fb.advance(np.zeros(4))
        assert np.array_equal(x1, x2) and r1 == r2
    assert fb.fell == plain.fell and fb.touchdown_log == plain.touchdown_log


def test_compiled_feedback_is_the_reference_feedback_at_every_control_step() -> None:
    theta = 0.3 * np.random.default_rng(1).standard_normal(N_PARAMS)
    w = FeedbackWalker(WalkerParams(trial_seconds=1.0))
    w.set_feedback(theta)
    w.reset(v0=0.1)
    for _ in range(100):
        x = w.observe()
        w.control_step()
        np.testing.assert_allclose(w._offset, feedback_of(theta, x), rtol=1e-12, atol=1e-12)
        mujoco.mj_step(w.model, w.data, nstep=w.nstep)


def _learner(seed: int, **kw: float) -> PGPELearner:
    return PGPELearner(FeedbackWalker(WalkerParams(trial_seconds=1.0)), PGPEConfig(**kw), seed=seed)  # type: ignore[arg-type]


def test_pgpe_pairs_are_symmetric_and_the_mean_moves_towards_the_better_half() -> None:
    """For any seed: a pair runs μ + ε then μ − ε from one start speed; μ is unchanged after the first half and moves
    along ±ε (towards the better half) after the second; σ stays within its bounds; runs are deterministic."""
    for seed in (0, 3):
        learner = _learner(seed)
        for _ in range(3):
            mu = learner.mu.copy()
            r_plus, *_ = learner.trial()
            theta_plus, eps = learner.walker.theta.copy(), learner._eps.copy()
            assert np.array_equal(learner.mu, mu) and np.allclose(theta_plus, mu + eps)
            r_minus, *_ = learner.trial()
            assert np.allclose(learner.walker.theta, mu - eps)
            step = learner.mu - mu
            if r_plus != r_minus:
                cos = step @ eps / (np.linalg.norm(step) * np.linalg.norm(eps))
                assert cos == pytest.approx(np.sign(r_plus - r_minus), abs=1e-9)
            p = learner.params
            assert np.all((learner.sigma >= p.sigma_min) & (learner.sigma <= p.sigma_max))
        a, b = _learner(seed).run(6), _learner(seed).run(6)
        assert a.returns == b.returns and np.array_equal(a.theta, b.theta) and a.theta.shape == (2 * N_PARAMS,)
    with pytest.raises(ValueError, match="sigma_min"):
        PGPEConfig(sigma_init=0.001)


def test_trials_to_streak_counts_the_first_walking_streak() -> None:
    falls = [False] * 25
    dist = [2.0] * 25
    dist[5] = 0.5
    assert trials_to_streak(falls, dist) == SUCCESS_RUN
    assert trials_to_streak(falls, dist, 1.0) == 5 + 1 + SUCCESS_RUN
    falls[12] = True
    assert trials_to_streak(falls, dist, 1.0) == 12 + 1 + SUCCESS_RUN
    assert trials_to_streak(falls, dist, 3.0) is None


def test_touchdown_section_is_at_the_pre_impact_clearance_of_the_right_sole() -> None:
    """Without feedback the robot takes a few steps: the section state has the right sole at SECTION_CLEARANCE."""
    w = FeedbackWalker(WalkerParams())
    w.reset(v0=0.15)
    st = _TouchdownStepper(w, lambda x: np.zeros(4))
    assert st.autonomous
    x = st.to_touchdown()
    assert x is not None and x.shape == (23,)
    saved = (w.data.qpos.copy(), w.data.qvel.copy())
    w.data.qpos[1:7], w.data.qvel[:7] = x[:6], x[6:13]
    mujoco.mj_kinematics(w.model, w.data)
    assert abs(st.clearance() - SECTION_CLEARANCE) < 2e-4
    w.data.qpos[:], w.data.qvel[:] = saved


def test_learn_task_cpg_biped_uses_pgpe_and_checks_the_algorithm(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["learn", "--task", "cpg_biped", "--set", "trials=2", "--set", "trial_seconds=1.0",
                 "--set", "plot=false", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stages"][0]["artifact"]["theta"] == [2 * N_PARAMS]  # PGPE's [μ, σ], not the NGnet's 36868
    assert main(["learn", "--task", "cpg_biped", "--set", "algorithm='natural'", "--out",
                 str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "algorithm" in err and "'pgpe'" in err and "Traceback" not in err
