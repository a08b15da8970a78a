"""CMA-ES over the compact feedback: the generation update, mirrored pairs, the probe and exploit rule, the option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from synergy_cpg_biped.cma import CMAES
from synergy_cpg_biped.es import ESConfig, ESLearner
from synergy_cpg_biped.feedback import N_PARAMS, FeedbackWalker
from synergy_cpg_biped.walker import WalkerParams

from pipeline.cli import main


def _minimise(f: object, centre: np.ndarray, generations: int) -> CMAES:
    es, rng = CMAES(np.zeros(centre.size), 0.3, 10), np.random.default_rng(0)
    for _ in range(generations):
        half = rng.standard_normal((5, centre.size))
        z = np.stack([half, -half], axis=1).reshape(10, centre.size)
        es.tell(z, np.array([-f(es.sample(zk)) for zk in z]))  # type: ignore[operator]
    return es


def test_cma_finds_the_optimum_of_an_ill_conditioned_quadratic_and_adapts_its_shape() -> None:
    """On f = Σ 10^(3i/9) (θ_i − c_i)² (condition number 1000) the mean reaches c; C learns the axes' scales (its
    principal spreads order like 1/√(curvature)); with the axes scaled equally it gets there too."""
    centre = np.linspace(-1.0, 1.0, N_PARAMS)
    scales = 10.0 ** (3.0 * np.arange(N_PARAMS) / (N_PARAMS - 1))
    es = _minimise(lambda t: float(np.sum(scales * (t - centre) ** 2)), centre, 300)
    assert np.max(np.abs(es.mean - centre)) < 1e-4
    spread = np.sqrt(np.diag(es.C))
    assert spread[0] > 10 * spread[-1]  # the flat axis is searched wider than the steep one
    sphere = _minimise(lambda t: float(np.sum((t - centre) ** 2)), centre, 150)
    assert np.max(np.abs(sphere.mean - centre)) < 1e-4 and sphere.sigma < 0.01
    with pytest.raises(ValueError, match="even popsize"):
        CMAES(np.zeros(3), 0.3, 5)


class _Logged(FeedbackWalker):
    """Records the feedback θ and the start speed of every trial."""

    def __init__(self) -> None:
        super().__init__(WalkerParams(trial_seconds=1.0))  # 1 s trials: cheap
        self.log: list[tuple[np.ndarray, float]] = []

    def reset(self, rng: np.random.Generator | None = None, v0: float | None = None) -> np.ndarray:
        assert v0 is not None
        self.log.append((self.theta.copy(), v0))
        return super().reset(rng, v0)


def _learner(seed: int) -> ESLearner:
    # walk_distance 0: any trial without a fall counts as a walk; exploit_rate 0: the first fall ends the exploitation;
    # only the mean is exploited
    return ESLearner(_Logged(), ESConfig(popsize=4, walk_distance=0.0, exploit_rate=0.0, exploit_samples=False),
                     seed=seed)


def test_es_runs_mirrored_pairs_from_one_start_then_the_mean_while_it_walks() -> None:
    """For any seed: a generation runs m ± σBDz as pairs, all from one start speed, and m moves only at its end;
    then the new mean is run (the probe) and run again while it does not fall; its first fall resumes the search;
    runs are deterministic."""
    reruns = 0
    for seed in (0, 2):
        learner = _learner(seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        on_mean, k, start = False, 0, 0.0
        for _ in range(40):
            mean = learner.mean.copy()
            _, fell, _, _ = learner.trial()
            theta, v0 = log[-1]
            if on_mean:
                assert np.array_equal(theta, mean) and np.array_equal(learner.mean, mean)
                reruns += not fell
                on_mean = not fell
                continue
            k += 1
            start = v0 if k == 1 else start
            assert v0 == start  # the whole generation from one start (shared_start = "generation")
            if k % 2 == 0:  # the mirror image of the previous sample
                np.testing.assert_allclose(theta + log[-2][0], 2 * mean, atol=1e-12)
            if k == learner.params.popsize:
                assert not np.array_equal(learner.mean, mean)
                on_mean, k = True, 0
            else:
                assert np.array_equal(learner.mean, mean)
        a, b = _learner(seed).run(12), _learner(seed).run(12)
        assert a.returns == b.returns and np.array_equal(a.theta, b.theta) and a.theta.shape == (2 * N_PARAMS,)
    assert reruns > 0  # the exploit branch was exercised, not only the probe
    with pytest.raises(ValueError, match="popsize"):
        ESConfig(popsize=5)


def test_learn_task_cpg_biped_accepts_cmaes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["learn", "--task", "cpg_biped", "--set", "algorithm='cmaes'", "--set", "trials=3",
                 "--set", "trial_seconds=1.0", "--set", "plot=false", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stages"][0]["artifact"]["theta"] == [2 * N_PARAMS]


def test_es_restarts_from_zero_when_the_search_runs_out_without_a_walking_mean() -> None:
    """restart_generations = 1 with a mean that never walks (5 m in a 1 s trial): after each generation the search
    starts again from θ = 0 with σ_init, and the next trial is a sample of the new search (no probe of θ = 0)."""
    cfg = ESConfig(popsize=4, walk_distance=5.0, restart_generations=1)
    learner = ESLearner(_Logged(), cfg, seed=1)
    for gen in range(1, 3):
        learner.trial()
        assert not np.array_equal(learner.walker.theta, learner.mean)  # a sample of the search, not the mean
        for _ in range(cfg.popsize - 1):
            learner.trial()
        assert learner.restarts == gen and not learner.mean.any() and learner.cma.sigma == cfg.sigma_init
    never = ESLearner(_Logged(), ESConfig(popsize=4, walk_distance=5.0), seed=1)
    never.run(12)
    assert never.restarts == 0 and never.cma.generation >= 2


def test_es_mean_failed_start_ranks_each_generation_from_where_the_mean_last_failed() -> None:
    """generation_start = "mean_failed": every generation after the first runs from the start speed of the mean's
    last trial that did not walk (walk_distance 0: fell or went backwards), a start the mean was seen to fail
    from; an unknown choice is refused."""
    checked = 0
    for seed in (0, 3):
        learner = ESLearner(_Logged(), ESConfig(popsize=4, walk_distance=0.0, generation_start="mean_failed",
                                                     exploit_samples=False),
                            seed=seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        failed_v0: float | None = None
        for _ in range(40):
            mean = learner.mean.copy()
            on_mean = learner._probe or learner._exploiting
            _, fell, dist, _ = learner.trial()
            theta, v0 = log[-1]
            if on_mean:
                assert np.array_equal(theta, mean)
                failed_v0 = v0 if fell or dist < 0.0 else failed_v0
            elif len(learner._y) == 1 and learner.cma.generation > 0:
                assert failed_v0 is not None and v0 == failed_v0  # the generation's first sample
                checked += 1
    assert checked > 0
    with pytest.raises(ValueError, match=r"ES parameter generation_start = .*: must be"):
        ESConfig(generation_start="worst")


def test_es_walk_sigma_factor_shrinks_the_step_once_when_the_mean_first_walks() -> None:
    """walk_sigma_factor = 0.5: the mean's first walk in a search halves σ; its later walks leave σ alone (only the
    generations' updates move it); the default factor 1 leaves σ to the updates alone."""
    for factor in (0.5, 1.0):
        learner = ESLearner(_Logged(), ESConfig(popsize=4, walk_distance=0.0, walk_sigma_factor=factor,
                                                     exploit_samples=False), seed=0)
        walks = 0
        for _ in range(40):
            on_mean, sigma = learner._probe or learner._exploiting, learner.cma.sigma
            _, fell, dist, _ = learner.trial()
            if on_mean:
                walked = not fell and dist >= 0.0
                first = walked and walks == 0
                walks += walked
                assert learner.cma.sigma == (sigma * factor if first else sigma)
        assert walks >= 2
    with pytest.raises(ValueError, match=r"ES parameter walk_sigma_factor = .*: must be"):
        ESConfig(walk_sigma_factor=0.0)


def test_es_exploit_rate_runs_the_mean_again_after_a_fall_while_its_walk_rate_holds() -> None:
    """exploit_rate = 0.6: after each of the mean's trials the next trial is the mean again exactly when that trial
    walked or the mean's walk rate since it last moved, (walks + 1) / (trials + 1.25), is at least 0.6; at least
    one fall is followed by the mean again (the rule at work, not only the default's)."""
    rate_cfg = ESConfig(popsize=4, walk_distance=0.0, exploit_rate=0.6, exploit_samples=False)
    after_fall = 0
    for seed in (0, 1, 2):
        learner = ESLearner(_Logged(), rate_cfg, seed=seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        runs = walks = 0
        expect_mean: bool | None = None
        for _ in range(60):
            probe, on_mean, mean = learner._probe, learner._probe or learner._exploiting, learner.mean.copy()
            if expect_mean is not None:
                assert on_mean == expect_mean
            _, fell, dist, _ = learner.trial()
            if not on_mean:
                expect_mean = None
                continue
            assert np.array_equal(log[-1][0], mean)
            runs, walks = (0, 0) if probe else (runs, walks)
            walked = not fell and dist >= 0.0
            runs, walks = runs + 1, walks + walked
            expect_mean = walked or (walks + 1) / (runs + 1.25) >= 0.6
            after_fall += expect_mean and not walked
    assert after_fall > 0
    with pytest.raises(ValueError, match=r"ES parameter exploit_rate = .*: must be"):
        ESConfig(exploit_rate=1.5)


def test_es_restart_from_best_starts_again_from_the_mean_that_walked_most_and_probes_it() -> None:
    """restart_from = "best" with restart_generations = 2: each restart's new mean is the mean that walked most
    often since it last moved over the run so far (counted here from the trials as run; θ = 0 while none walked),
    with σ_init and C = I, and the next trial runs that mean (a probe) once it is a walker; an unknown choice is
    refused."""
    cfg = ESConfig(popsize=4, walk_distance=0.3, restart_generations=2, exploit_rate=0.0, restart_from="best",
                   exploit_samples=False)
    from_walker = 0
    for seed in (0, 1):
        learner = ESLearner(_Logged(), cfg, seed=seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        best, best_walks, walks = np.zeros(N_PARAMS), 0, 0
        for _ in range(80):
            probe, on_mean, restarts = learner._probe, learner._probe or learner._exploiting, learner.restarts
            _, fell, dist, _ = learner.trial()
            if on_mean:
                walks = (0 if probe else walks) + (not fell and dist >= cfg.walk_distance)
                if walks > best_walks:
                    best, best_walks = log[-1][0].copy(), walks
            if learner.restarts > restarts:
                assert np.array_equal(learner.mean, best) and learner.cma.sigma == cfg.sigma_init
                assert np.array_equal(learner.cma.C, np.eye(N_PARAMS))
                assert learner._probe == (best_walks > 0)
                from_walker += best_walks > 0
    assert from_walker > 0
    with pytest.raises(ValueError, match=r"ES parameter restart_from = .*: must be"):
        ESConfig(restart_from="random")


def test_es_exploit_samples_runs_a_walking_sample_again_then_resumes_its_generation() -> None:
    """exploit_samples = True (exploit_rate 0, a walk: 0.3 m in the 1 s trial): a generation's sample that walked
    is run again at once from fresh starts while it walks, the mean unmoved; its first trial that does not walk
    hands back to the generation's next sample (the mirror image of a pair's first), or to the probe of the new
    mean if the generation had ended; the re-runs do not count as samples (each generation still updates after
    popsize samples)."""
    cfg = ESConfig(popsize=4, walk_distance=0.3, exploit_rate=0.0, exploit_samples=True)
    reruns = 0
    for seed in (0, 1):
        learner = ESLearner(_Logged(), cfg, seed=seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        exploited: np.ndarray | None = None
        for _ in range(60):
            gen, mean, on_mean = learner.cma.generation, learner.mean.copy(), learner._probe or learner._exploiting
            samples_before = len(learner._y)
            _, fell, dist, _ = learner.trial()
            theta = log[-1][0]
            walked = not fell and dist >= cfg.walk_distance
            if exploited is not None:  # a re-run of the walking sample
                assert np.array_equal(theta, exploited) and np.array_equal(learner.mean, mean)
                assert len(learner._y) == samples_before and learner.cma.generation == gen
                reruns += 1
                exploited = exploited if walked else None
                if exploited is None:  # handed back: the probe if the generation had ended, else its next sample
                    assert learner._probe == (len(learner._y) == 0) and not learner._exploiting
            elif not on_mean and walked:  # a sample that walked: run again next
                exploited = theta.copy()
        assert learner.cma.generation >= 2
    assert reruns > 0


def test_es_learned_feedback_is_the_last_trials_theta_if_it_walked_else_the_mean() -> None:
    """With exploit_samples the success run is often a sample's: after every trial the learned θ (``learned``,
    ``theta[:10]``, what a run at success returns) is that trial's θ if it walked, else the search's mean; both
    cases occur, and a sample's walk among them."""
    cfg = ESConfig(popsize=4, walk_distance=0.3, exploit_rate=0.0)
    seen = {"walked": 0, "sample": 0, "mean": 0}
    for seed in (0, 1):
        learner = ESLearner(_Logged(), cfg, seed=seed)
        log = learner.walker.log  # type: ignore[attr-defined]
        for _ in range(40):
            _, fell, dist, _ = learner.trial()
            theta = log[-1][0]
            if not fell and dist >= cfg.walk_distance:
                assert np.array_equal(learner.learned, theta) and np.array_equal(learner.theta[:N_PARAMS], theta)
                seen["walked"] += 1
                seen["sample"] += not np.array_equal(theta, learner.mean)
            else:
                assert np.array_equal(learner.learned, learner.mean)
                seen["mean"] += 1
    assert min(seen.values()) > 0, seen


def test_es_stall_generations_restarts_a_search_that_went_that_many_generations_without_a_walk() -> None:
    """stall_generations = 2 (the other restart rules off; a walk: 0.3 m in the 1 s trial): a search starts again
    from θ = 0 with σ_init at exactly the generations' ends where 2 generations have passed since its last walking
    trial (any trial: sample, probe or re-run; its start while none walked), counted here from the trials as run;
    both a restart and a generation that ends without one (a recent walk) occur."""
    cfg = ESConfig(popsize=4, walk_distance=0.3, stall_generations=2, restart_generations=0, restart_sigma=0.0)
    kept = restarted = 0
    for seed in (0, 1):
        learner = ESLearner(_Logged(), cfg, seed=seed)
        last_walk = 0
        for _ in range(80):
            gen, restarts = learner.cma.generation, learner.restarts
            _, fell, dist, _ = learner.trial()
            last_walk = gen if not fell and dist >= cfg.walk_distance else last_walk
            if learner.restarts > restarts:
                assert gen + 1 - last_walk >= cfg.stall_generations
                assert not learner.mean.any() and learner.cma.sigma == cfg.sigma_init and learner.cma.generation == 0
                last_walk, restarted = 0, restarted + 1
            elif learner.cma.generation > gen:  # a generation ended and the search went on
                assert learner.cma.generation - last_walk < cfg.stall_generations
                kept += 1
    assert restarted > 0 and kept > 0
    with pytest.raises(ValueError, match=r"ES parameter stall_generations = .*: must be"):
        ESConfig(stall_generations=-1)
