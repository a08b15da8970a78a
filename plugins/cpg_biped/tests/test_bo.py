"""The Bayesian-optimisation learner over the compact feedback: exploit rule, bounds, determinism, plugin option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from synergy_cpg_biped.bo import BOConfig, BOLearner, surrogate
from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.walker import WalkerParams

from pipeline.cli import main


def _learner(seed: int, **kw: float) -> BOLearner:
    # 1 s trials (cheap); walk_distance 0: any trial without a fall makes its θ exploitable
    cfg = BOConfig(**{"n_init": 4, "n_candidates": 50, "walk_distance": 0.0, **kw})  # type: ignore[arg-type]
    return BOLearner(FeedbackWalker(WalkerParams(trial_seconds=1.0)), cfg, seed=seed)


def test_bo_exploits_a_theta_until_it_fails_and_explores_within_the_bounds() -> None:
    """For any seed: a trial re-runs the incumbent (a θ of walk rate ≥ exploit_rate, here: trials without a fall)
    when there is one, else a new θ in the box (then no θ has that rate); the first θ is the oscillator alone; runs
    are deterministic."""
    exploited = 0
    for seed in (0, 5):
        learner = _learner(seed)
        for _ in range(14):
            inc = learner._incumbent()
            n_before = len(learner.thetas)
            rates = [learner.walk_rate(i) for i in range(n_before)]
            learner.trial()
            if inc is None:
                assert len(learner.thetas) == n_before + 1 and all(r < learner.params.exploit_rate for r in rates)
            else:
                assert len(learner.thetas) == n_before and np.array_equal(learner.walker.theta, learner.thetas[inc])
                assert rates[inc] == max(rates) >= learner.params.exploit_rate
                exploited += 1
        assert not learner.thetas[0].any()
        bound = learner.params.bound
        assert all(np.all(np.abs(t) <= bound) for t in learner.thetas)
        for runs in learner.runs:  # a θ whose first trial fell is never run again (its rate: 1 / 2.25)
            assert not (runs[0][1] and len(runs) > 1)
        a, b = _learner(seed).run(8), _learner(seed).run(8)
        assert a.returns == b.returns and np.array_equal(a.theta, b.theta) and a.theta.shape == (2 * N_PARAMS,)
    assert exploited > 0  # the rule above was exercised, not only the explore branch
    with pytest.raises(ValueError, match="n_init"):
        BOConfig(n_init=1)


def test_bo_surrogate_ranks_walking_above_standing_and_a_late_fall_above_an_early_one() -> None:
    p = BOConfig()
    walk, stand = surrogate(p, 1.0, 2.5, False), surrogate(p, 1.0, 0.2, False)
    late, early = surrogate(p, 0.9, 0.2, True), surrogate(p, 0.1, 0.2, True)
    assert walk > stand > late > early
    assert surrogate(p, 1.0, 50.0, False) == surrogate(p, 1.0, p.max_distance, False)  # one lucky run is capped


def test_learn_task_cpg_biped_accepts_bo(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["learn", "--task", "cpg_biped", "--set", "algorithm='bo'", "--set", "trials=3",
                 "--set", "trial_seconds=1.0", "--set", "plot=false", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stages"][0]["artifact"]["theta"] == [2 * N_PARAMS]
