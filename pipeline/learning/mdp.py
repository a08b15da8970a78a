"""Finite MDPs with exact average-reward quantities, and the 3-state MDP of ch. 2.4 / App. A.

For an ergodic finite MDP controlled by a differentiable policy π(a|s; θ), everything the policy-gradient
methods need can be computed exactly with matrix algebra (ch. 2.4; Baxter & Bartlett 2001):

- P_π[s, s'] = Σ_a π(a|s) p(s'|s, a)                                            (eq. 2.29)
- the stationary distribution d: dᵀ P_π = dᵀ, Σ d = 1                           (eq. 2.28)
- the average reward η = Σ_s d(s) r_π(s), r_π(s) = Σ_a π(a|s) r(s, a)          (eq. 2.26)
- its gradient ∇η = dᵀ (∇P_π)(I − P_π + e dᵀ)⁻¹ r_π + dᵀ ∇r_π                  (eq. 2.30; the second term
  vanishes for state rewards, as in the dissertation)
- the Fisher matrix F = Σ_s d(s) Σ_a π(a|s) ∇log π ∇log πᵀ                       (eq. 2.33), the natural
  gradient F⁻¹∇η (eq. 2.32), and the ARM-PG direction ∇η / (∇ηᵀ∇η) (eq. A.6) or (G + εI)⁻¹∇η with
  G = ∇η∇ηᵀ (eq. A.1–A.2; for this rank-one G it equals ∇η / (∇ηᵀ∇η + ε)).

The 3-state MDP (:func:`three_state_mdp`)
-----------------------------------------
The dissertation takes it from Baxter & Bartlett (it cites 2001a/b; the MDP is set out in J. Baxter,
P. L. Bartlett and L. Weaver, "Experiments with infinite-horizon, policy-gradient estimation", JAIR 15:351–381,
2001) and prints the rewards, the policy form and two of the features, but not the transition table.
Provenance of every number:

- states {A, B, C}, actions {a₁, a₂}; r = [0, 0, 1] — dissertation eq. 2.26 (App. A also uses [1, 0, 0] and
  [0, 1, 1], Fig. A.1/A.2).
- φ₁ = (12/18, 6/18, 5/18), φ₂ = (6/18, 12/18, 5/18) over (A, B, C) — dissertation §2.4.
- **Assumption**: φ₃ = φ₁ and φ₄ = φ₂ (the dissertation names φ₃, φ₄ in eq. 2.27 without values). Then π depends
  on θ only through (θ₁ − θ₃, θ₂ − θ₄): the parameterisation is redundant and the Fisher matrix is singular,
  which is why the natural gradient here is regularised (or uses the pseudo-inverse).
- **Transition table**: the public reimplementation of that MDP in Aberdeen's libPG (``libpgrl``,
  ``simulators/ThreeState/ThreeState.cc``, "a simple ThreeState POMDP described in the Baxter, Bartlett, Weaver
  JAIR paper in 2001"), as quoted in this project's issue #22 (the file itself was not reachable offline when
  this table was entered; libPG uses the same features and rewards (1, −1, 8)):

  ====== ====== ===== ===== =====
  origin action p(A)  p(B)  p(C)
  ====== ====== ===== ===== =====
  A      a₁     0.2   0.8   0.0
  A      a₂     0.8   0.2   0.0
  B      a₁     0.8   0.0   0.2
  B      a₂     0.2   0.0   0.8
  C      a₁     0.2   0.8   0.0
  C      a₂     0.8   0.2   0.0
  ====== ====== ===== ===== =====

  Every row sums to 1 and the chain is ergodic for every policy (C is reached only from B, and left at once).
  Evidence that it is the dissertation's MDP: at θ = 0 with r = [0, 0, 1], Fig. 2.3's step sizes (PG α = 0.1,
  NPG α = 0.003, "tuned so that the initial slope is close") give an NPG/PG initial-slope ratio of 0.95 here
  (tested), against 0.53 under the table this module used before (entered from memory; it made C with a₁
  absorbing, so the r = [0, 0, 1] optimum was trivial).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import ConfigError, InputError
from pipeline.learning._checks import count, finite_array, positive
from pipeline.learning.policy import SoftmaxPolicy

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: p(s'|s, a) for the 3-state MDP, indexed [s, a, s'] with s ∈ (A, B, C), a ∈ (a₁, a₂) — see the module docstring.
THREE_STATE_TRANSITIONS = np.array([
    [[0.2, 0.8, 0.0], [0.8, 0.2, 0.0]],
    [[0.8, 0.0, 0.2], [0.2, 0.0, 0.8]],
    [[0.2, 0.8, 0.0], [0.8, 0.2, 0.0]],
])
#: φ₁, φ₂ over (A, B, C) (dissertation §2.4).
THREE_STATE_PHI = np.array([[12.0, 6.0], [6.0, 12.0], [5.0, 5.0]]) / 18.0


class FiniteMDP:
    """A finite MDP: transitions p(s'|s, a) (S, A, S) and rewards r(s) (S,) or r(s, a) (S, A)."""

    def __init__(self, transitions: ArrayLike, rewards: ArrayLike) -> None:
        p = finite_array("transitions", transitions, (None, None, None))
        n_s, n_a, n_s2 = p.shape
        if n_s != n_s2 or n_s < 1 or n_a < 1:
            raise InputError(f"transitions: expected shape (S, A, S), got {p.shape}", shape=p.shape)
        if np.any(p < 0):
            raise InputError("transitions: probabilities must be >= 0", indices=np.argwhere(p < 0)[:5].tolist())
        sums = p.sum(axis=2)
        bad = np.argwhere(np.abs(sums - 1.0) > 1e-9)
        if bad.size:
            s, a = bad[0]
            raise InputError(f"transitions: each p(·|s, a) must sum to 1; (s={s}, a={a}) sums to {sums[s, a]:.6g}",
                             rows=bad.tolist())
        r = finite_array("rewards", rewards)
        if r.shape == (n_s,):
            r = np.repeat(r[:, None], n_a, axis=1)
            self.state_rewards = True
        elif r.shape == (n_s, n_a):
            self.state_rewards = False
        else:
            raise InputError(f"rewards: expected ({n_s},) or ({n_s}, {n_a}), got {r.shape}", shape=r.shape)
        self.transitions: FloatArray = p
        self.rewards: FloatArray = r

    @property
    def n_states(self) -> int:
        return self.transitions.shape[0]

    @property
    def n_actions(self) -> int:
        return self.transitions.shape[1]

    def _pi(self, pi: ArrayLike) -> FloatArray:
        p = finite_array("pi", pi, (self.n_states, self.n_actions))
        if np.any(p < 0) or np.any(np.abs(p.sum(axis=1) - 1.0) > 1e-9):
            raise InputError("pi: each row π(·|s) must be a probability vector")
        return p

    def state_transitions(self, pi: ArrayLike) -> FloatArray:
        """P_π (S, S) (eq. 2.29)."""
        out: FloatArray = np.einsum("sa,sat->st", self._pi(pi), self.transitions)
        return out

    def stationary(self, pi: ArrayLike) -> FloatArray:
        """d (S,) with dᵀP_π = dᵀ, Σd = 1 (eq. 2.28); refuses a policy whose chain has no unique one."""
        return _stationary(self.state_transitions(pi))

    def average_reward(self, pi: ArrayLike) -> float:
        """η = Σ_s d(s) Σ_a π(a|s) r(s, a) (eq. 2.26)."""
        p = self._pi(pi)
        return float(self.stationary(p) @ np.sum(p * self.rewards, axis=1))

    def sample_path(self, pi: ArrayLike, steps: int, rng: np.random.Generator, start: int = 0
                    ) -> tuple[IntArray, IntArray]:
        """Simulate: states (steps + 1,) from ``start``, actions (steps,) drawn from π (S, A)."""
        p = self._pi(pi)
        steps = count("steps", steps)
        if not 0 <= int(start) < self.n_states:
            raise InputError(f"start must be a state index in [0, {self.n_states}), got {start!r}")
        cum_pi = [list(np.cumsum(row)) for row in p]
        cum_p = [[list(np.cumsum(row)) for row in rows] for rows in self.transitions]
        u = rng.random((steps, 2)).tolist()
        last_a, last_s = self.n_actions - 1, self.n_states - 1
        states = [int(start)]
        actions = []
        s = int(start)
        for ua, us in u:
            a = min(bisect.bisect_right(cum_pi[s], ua), last_a)
            s = min(bisect.bisect_right(cum_p[s][a], us), last_s)
            actions.append(a)
            states.append(s)
        return np.array(states, dtype=np.int64), np.array(actions, dtype=np.int64)


def _stationary(p_pi: FloatArray) -> FloatArray:
    """Solve dᵀ(I − P + 11ᵀ) = 1ᵀ, which has a unique solution exactly when the chain has one recurrent class."""
    n = p_pi.shape[0]
    a = np.eye(n) - p_pi + 1.0
    try:
        d = np.linalg.solve(a.T, np.ones(n))
    except np.linalg.LinAlgError:
        d = np.full(n, np.nan)
    if not np.all(np.isfinite(d)) or np.abs(d @ p_pi - d).max() > 1e-8 or d.min() < -1e-9:
        raise InputError("the Markov chain under this policy has no unique stationary distribution (it is not "
                         "ergodic); use a policy with π(a|s) > 0 everywhere or another MDP")
    d = np.clip(d, 0.0, None)
    out: FloatArray = d / d.sum()
    return out


def _fisher(pi: FloatArray, scores: FloatArray, d: FloatArray) -> FloatArray:
    x = scores.reshape(-1, scores.shape[-1])
    out: FloatArray = (x * (d[:, None] * pi).ravel()[:, None]).T @ x
    return out


@dataclass(frozen=True)
class ExactGradients:
    """Exact η, ∇η, Fisher matrix, natural and ARM-PG directions of a softmax policy on a finite MDP.

    ``psi`` (S, A, n) holds the policy's action features for every state.
    """

    mdp: FiniteMDP
    policy: SoftmaxPolicy
    psi: FloatArray

    def __post_init__(self) -> None:
        want = (self.mdp.n_states, self.mdp.n_actions, self.policy.n_params)
        if np.shape(self.psi) != want:
            raise InputError(f"psi: expected (S, A, n) = {want}, got {np.shape(self.psi)}")

    def probs(self, theta: ArrayLike) -> FloatArray:
        return self.policy.probs(theta, self.psi)

    def _at(self, theta: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(π (S, A), scores (S, A, n), P_π (S, S), d (S,)) at θ, computed once."""
        pi = self.policy.probs(theta, self.psi)
        scores = self.psi - np.sum(pi[:, :, None] * self.psi, axis=1, keepdims=True)
        p_pi = np.sum(pi[:, :, None] * self.mdp.transitions, axis=1)
        return pi, scores, p_pi, _stationary(p_pi)

    def eta(self, theta: ArrayLike) -> float:
        """Average reward η(θ) (eq. 2.26)."""
        pi, _, _, d = self._at(theta)
        return float(d @ np.sum(pi * self.mdp.rewards, axis=1))

    def _gradient(self, pi: FloatArray, scores: FloatArray, p_pi: FloatArray, d: FloatArray) -> FloatArray:
        # ∇η = Σ_s d(s) Σ_a π(a|s) ∇log π(a|s) [r(s, a) + Σ_s' p(s'|s, a) h(s')]: eq. 2.30 with
        # ∂P_π/∂θ = Σ_a π ∇log π p(·|s, a) and h = (I − P_π + e dᵀ)⁻¹ r_π, plus dᵀ∇r_π.
        n = d.size
        r_pi = np.sum(pi * self.mdp.rewards, axis=1)
        h = np.linalg.solve(np.eye(n) - p_pi + np.outer(np.ones(n), d), r_pi)
        weight = d[:, None] * pi * (self.mdp.transitions @ h + self.mdp.rewards)
        out: FloatArray = weight.ravel() @ scores.reshape(-1, scores.shape[-1])
        return out

    def gradient(self, theta: ArrayLike) -> FloatArray:
        """∇η(θ) (eq. 2.30, with the dᵀ∇r_π term for action-dependent rewards)."""
        return self._gradient(*self._at(theta))

    def fisher(self, theta: ArrayLike) -> FloatArray:
        """F(θ) = Σ_s d(s) Σ_a π(a|s) ∇log π ∇log πᵀ (eq. 2.33)."""
        pi, scores, _, d = self._at(theta)
        return _fisher(pi, scores, d)

    def natural_gradient(self, theta: ArrayLike, reg: float = 1e-6) -> FloatArray:
        """(F + εI)⁻¹ ∇η (eq. 2.32, regularised because F is singular for redundant parameterisations; ε = 0
        uses the pseudo-inverse)."""
        return self._direction("npg", self._at(theta), positive("reg", reg, allow_zero=True))

    def arm_direction(self, theta: ArrayLike, reg: float = 0.0) -> FloatArray:
        """ARM-PG: ∇η / (∇ηᵀ∇η + ε) — eq. A.6 for ε = 0, eq. A.2 with Ĝ = ∇η∇ηᵀ + εI for ε > 0."""
        return self._direction("arm", self._at(theta), positive("reg", reg, allow_zero=True))

    def direction(self, method: str, theta: ArrayLike, reg: float | None = None) -> FloatArray:
        """The update direction of ``method`` ∈ {"pg", "npg", "arm"} at θ.

        ``reg`` is ε: the NPG's Fisher regulariser (default 1e-6; 0 uses the pseudo-inverse) or ARM-PG's
        (default 1e-6, eq. A.2 with Ĝ = G + εI; 0 is eq. A.6 exactly, whose step α/‖∇η‖ grows without bound as
        the policy saturates towards an optimum at infinity — it overflows within a few steps there).
        """
        return self._direction(method, self._at(theta), reg)

    def _direction(self, method: str, at: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
                   reg: float | None) -> FloatArray:
        g = self._gradient(*at)
        if method == "pg":
            return g
        if method == "arm":
            gg = float(g @ g) + (1e-6 if reg is None else reg)
            return g / gg if gg > 0 else np.zeros_like(g)
        if method == "npg":
            f = _fisher(at[0], at[1], at[3])
            reg = 1e-6 if reg is None else reg
            inv = np.linalg.pinv(f, rcond=1e-10) if reg == 0.0 else np.linalg.inv(f + reg * np.eye(f.shape[0]))
            out: FloatArray = inv @ g
            return out
        raise ConfigError(f"unknown method {method!r}; choose one of 'pg', 'npg', 'arm'", method=method)

    def ascend(self, method: str, theta0: ArrayLike, alpha: float, iterations: int, reg: float | None = None
               ) -> tuple[FloatArray, FloatArray]:
        """θ ← θ + α·direction for ``iterations`` steps; returns (η per iterate (N+1,), θ per iterate (N+1, n))."""
        if method not in ("pg", "npg", "arm"):
            raise ConfigError(f"unknown method {method!r}; choose one of 'pg', 'npg', 'arm'", method=method)
        alpha = positive("alpha", alpha)
        reg = None if reg is None else positive("reg", reg, allow_zero=True)
        iterations = count("iterations", iterations, minimum=0)
        theta = finite_array("theta0", theta0, (self.policy.n_params,)).copy()
        thetas = np.empty((iterations + 1, theta.size))
        etas = np.empty(iterations + 1)
        for k in range(iterations + 1):
            at = self._at(theta)
            thetas[k] = theta
            etas[k] = float(at[3] @ np.sum(at[0] * self.mdp.rewards, axis=1))
            if k < iterations:
                theta = theta + alpha * self._direction(method, at, reg)
        return etas, thetas

    def optimum(self) -> float:
        """The best average reward of any deterministic stationary policy, from its best start state.

        An upper bound on η over the softmax family, reached in the limit θ → ∞ when the features can express
        that deterministic policy (true for the 3-state MDP with all three reward vectors used here).
        """
        best = -np.inf
        for choice in np.ndindex(*(self.mdp.n_actions,) * self.mdp.n_states):
            pi = np.zeros((self.mdp.n_states, self.mdp.n_actions))
            pi[np.arange(self.mdp.n_states), choice] = 1.0
            p_pi = self.mdp.state_transitions(pi)
            # average reward of a possibly multichain policy from the uniform start: Cesàro limit
            n = self.mdp.n_states
            avg = np.linalg.matrix_power((np.eye(n) + p_pi) / 2.0, 4096)
            r_pi = np.sum(pi * self.mdp.rewards, axis=1)
            best = max(best, float(np.max(avg @ r_pi)))
        return best


def three_state_mdp(rewards: ArrayLike = (0.0, 0.0, 1.0)) -> FiniteMDP:
    """The 3-state MDP of ch. 2.4 (transition table: see the module docstring for its source and caveats)."""
    return FiniteMDP(THREE_STATE_TRANSITIONS, rewards)


def three_state_features() -> FloatArray:
    """ψ (3, 2, 4): ψ(s, a₁) = [φ₁(s), φ₂(s), 0, 0], ψ(s, a₂) = [0, 0, φ₃(s), φ₄(s)], φ₃ = φ₁, φ₄ = φ₂ (eq. 2.27)."""
    psi = np.zeros((3, 2, 4))
    psi[:, 0, :2] = THREE_STATE_PHI
    psi[:, 1, 2:] = THREE_STATE_PHI
    return psi


def three_state_problem(rewards: ArrayLike = (0.0, 0.0, 1.0)) -> ExactGradients:
    """The 3-state MDP with its 4-parameter softmax policy (eq. 2.26–2.27), ready for exact gradients."""
    return ExactGradients(three_state_mdp(rewards), SoftmaxPolicy(4), three_state_features())
