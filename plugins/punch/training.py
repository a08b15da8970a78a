"""The training loops of the punch task, with checkpoints: the actor-critic of ch. 4.4 and PGPE.

Policy: Gaussian, mean ``μ(x) = θᵀφ(x)`` on a 10 × 10 grid of Gaussians over (CoM x ∈ (−1, 0), t ∈ (0.5, 4)),
fixed σ; critic ``V(x) = wᵀφ(x)`` on the same basis, TD(0); eq. 4.23 online:
``D_t = β D_{t−1} + ∇log π``, ``θ ← θ + α D_t δ_t`` (:class:`pipeline.learning.ActorCritic`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pipeline.errors import InputError
from pipeline.learning import PGPE, ActorCritic, GaussianGrid, GaussianPolicy, TDCritic
from plugins.punch.env import PunchEnv, run_episode
from plugins.punch.options import ActorCriticConfig, PgpeConfig

Vec = NDArray[np.float64]

GRID_LOWS = (-1.0, 0.5)
GRID_HIGHS = (0.0, 4.0)
GRID_COUNTS = (10, 10)


def make_grid() -> GaussianGrid:
    """The 10 × 10 Gaussian basis over (CoM x, t) of ch. 4.5.1 (not normalised)."""
    return GaussianGrid(GRID_LOWS, GRID_HIGHS, GRID_COUNTS, normalized=False)


@dataclass
class LearnState:
    """Everything needed to continue a run: parameters, the curve so far and the generator's state."""

    theta: Vec
    weights: Vec
    curve: list[float]
    momentum: list[float]
    rng: np.random.Generator
    evaluations: list[tuple[int, float, bool]] = field(default_factory=list)
    """(episodes learnt, ball momentum of the mean policy, lost ground contact) of each periodic evaluation."""
    best_theta: Vec | None = None
    """The mean policy of the evaluation with the largest momentum that kept ground contact (None: none yet)."""

    def record_evaluation(self, episodes: int, env: PunchEnv) -> None:
        """Append the evaluation ``env`` just ran (the mean policy ``self.theta``); keep the best policy."""
        lost = env.jumped or env.fell
        if not lost and all(m < env.ball_momentum or gone for _, m, gone in self.evaluations):
            self.best_theta = self.theta.copy()
        self.evaluations.append((episodes, env.ball_momentum, lost))

    def save(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, theta=self.theta, weights=self.weights, curve=np.array(self.curve),
                 momentum=np.array(self.momentum), rng=np.array(json.dumps(self.rng.bit_generator.state)),
                 evaluations=np.array(json.dumps(self.evaluations)),
                 best_theta=np.zeros(0) if self.best_theta is None else self.best_theta)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path, n_features: int) -> LearnState:
        try:
            with np.load(path) as z:
                theta, weights = np.array(z["theta"]), np.array(z["weights"])
                curve, momentum = z["curve"].tolist(), z["momentum"].tolist()
                rng_state = json.loads(str(z["rng"]))
                saved = json.loads(str(z["evaluations"])) if "evaluations" in z else []  # before 0.3
                evaluations = [(int(e), float(m), bool(j)) for e, m, j in saved]
                best = np.array(z["best_theta"]) if "best_theta" in z else np.zeros(0)
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{path}: not a punch checkpoint ({exc}); give the checkpoint.npz a punch run "
                             "wrote, or leave `resume` empty", path=str(path)) from None
        if theta.shape != (n_features,) or weights.shape != (n_features,):
            raise InputError(f"{path}: checkpoint has {theta.shape} policy parameters, this learner needs "
                             f"({n_features},)", path=str(path))
        rng = np.random.default_rng()
        rng.bit_generator.state = rng_state
        return cls(theta, weights, curve, momentum, rng, evaluations, best if best.size else None)


def train(env: PunchEnv, hyper: ActorCriticConfig, episodes: int, state: LearnState,
          on_episode: Callable[[int, LearnState], None] | None = None, eval_every: int = 0,
          eval_env: PunchEnv | None = None, stop_momentum: float | None = None) -> LearnState:
    """Run episodes ``len(state.curve) .. episodes − 1``, updating ``state`` in place; returns it.

    ``eval_every`` > 0: after every that many episodes, run the mean policy once in ``eval_env`` (default
    ``env``; it uses no random numbers) and append (episodes, ball momentum, lost contact) to
    ``state.evaluations``. ``stop_momentum``: stop after the first such evaluation with at least this ball
    momentum and ground contact kept.
    """
    grid = make_grid()
    policy = GaussianPolicy(grid.n_features, sigma=hyper.sigma)
    critic = TDCritic(grid.n_features, alpha=hyper.critic_rate, gamma=hyper.discount, weights=state.weights)
    learner = ActorCritic(policy, critic, alpha=hyper.actor_rate, theta=state.theta)
    _evaluate_start(env if eval_env is None else eval_env, state, eval_every)
    for episode in range(len(state.curve), episodes):
        learner.reset()
        x = env.reset()
        phi = grid(x)
        total = 0.0
        while not env.done:
            a = learner.act(phi, state.rng)
            x, r, done = env.step(float(np.asarray(a).ravel()[0]))
            phi_next = grid(x)
            learner.step(phi, a, r, phi_next, done=done)
            phi = phi_next
            total += r
        state.theta, state.weights = learner.theta.copy(), critic.weights.copy()
        state.curve.append(total)
        state.momentum.append(env.ball_momentum)
        if eval_every > 0 and (episode + 1) % eval_every == 0:
            probe = eval_env or env
            run_episode(probe, mean_action(state.theta))
            state.record_evaluation(episode + 1, probe)
        if on_episode is not None:
            on_episode(episode, state)
        if reached(state, stop_momentum):
            break
    return state


def reached(state: LearnState, stop_momentum: float | None) -> bool:
    """Whether the newest evaluation (after at least one learning episode) kept ground contact with at least
    ``stop_momentum`` (None: never)."""
    if stop_momentum is None or not state.evaluations:
        return False
    episodes, momentum, lost = state.evaluations[-1]
    return episodes > 0 and episodes == len(state.curve) and momentum >= stop_momentum and not lost


def _evaluate_start(env: PunchEnv, state: LearnState, eval_every: int) -> None:
    """A fresh run with evaluations evaluates its initial mean policy first (episode 0), so that the kept best
    policy is never worse than the start."""
    if eval_every > 0 and not state.curve and not state.evaluations:
        run_episode(env, mean_action(state.theta))
        state.record_evaluation(0, env)


def train_pgpe(env: PunchEnv, hyper: PgpeConfig, episodes: int, state: LearnState,
               on_episode: Callable[[int, LearnState], None] | None = None, eval_every: int = 0,
               stop_momentum: float | None = None) -> LearnState:
    """PGPE (:class:`pipeline.learning.PGPE`) on the same deterministic policy ``μ(x) = θᵀφ(x)``: episodes in
    pairs ``θ = m ± ε``; ``state.theta`` is the mean m, ``state.weights`` the exploration std s. Runs pairs until
    ``episodes`` (even) have been run, or until an evaluation reaches ``stop_momentum`` (as :func:`train`); the
    evaluations and ``on_episode`` come after each pair."""
    grid = make_grid()
    std = state.weights if np.any(state.weights > 0) else None
    pgpe = PGPE(grid.n_features, hyper.sigma, hyper.rate, hyper.sigma_rate, mean=state.theta, std=std,
                sigma_update=hyper.sigma_update)

    def episode_return(theta: Vec) -> float:
        ret = run_episode(env, mean_action(theta, grid))
        state.curve.append(ret)
        state.momentum.append(env.ball_momentum)
        return ret

    _evaluate_start(env, state, eval_every)
    while len(state.curve) + 2 <= episodes:
        eps = pgpe.sample(state.rng)
        r_plus = episode_return(pgpe.mean + eps)
        r_minus = episode_return(pgpe.mean - eps)
        pgpe.update(eps, r_plus, r_minus, state.curve)
        state.theta, state.weights = pgpe.mean.copy(), pgpe.std.copy()
        done = len(state.curve)
        last = state.evaluations[-1][0] if state.evaluations else 0
        if eval_every > 0 and done // eval_every > last // eval_every:  # the first pair past each multiple
            run_episode(env, mean_action(state.theta, grid))
            state.record_evaluation(done, env)
        if on_episode is not None:
            on_episode(done - 1, state)
        if reached(state, stop_momentum):
            break
    return state


def mean_action(theta: Vec, grid: GaussianGrid | None = None) -> Callable[[Vec], float]:
    """The deterministic policy μ(x) = θᵀφ(x) as a function of the state."""
    grid = grid or make_grid()

    def act(x: Vec) -> float:
        return float(grid(x) @ theta)

    return act
