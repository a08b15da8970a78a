"""The return map of ch. 3.5.4 on a gait-event section: touch-down of the right foot, stride to stride.

The event is the right foot switch closing in the knee machine's swing (its touch-down count rises). The section is
taken just before it, on the pre-impact surface where the descending right sole's clearance (sphere bottom height)
crosses :data:`SECTION_CLEARANCE` for the last time before that touch-down: the state there is interpolated
linearly between the two control steps around the crossing, so the section is a smooth surface in the state and
not the 2 ms grid, and no interpolation straddles the impact (at zero clearance one of the two control steps is
already after it, and the velocities jump). The section state is the one the next stride depends on:

- the robot: pitch, hips, knees (qpos 2–6) and all 7 velocities (the body height, qpos 1, is left out of the fit: on
  the section it is fixed by the sole touching the ground; the walking distance is left out as in the text);
- the CPG: z_1..4, p_1..4, and the knee machine's 2 filtered targets (its discrete phases are the same at every
  right touch-down);
- the policy: nothing for a time-invariant feedback law (:class:`~synergy_cpg_biped.feedback.FeedbackWalker`, the
  NGnet mean under policy rate "control"); under policy rate "learn" the held action (4) and the time since the last
  learning step (the policy clock's phase, a whole number of control steps: it is recorded, not interpolated, and
  fitted like the other coordinates).

The fixed point x* is the section state after ``warm_strides`` strides from v0 (or the first one after it whose
next two strides last the gait's median stride, within ``max_stride_change``: a gait that stumbles now and then
has another touch-down event there); each sample perturbs every coordinate
just after the fixed point (:func:`synergy_cpg_biped.analysis._perturb`, Gaussian, ``scale`` × a per-dimension
size, the stance sole re-seated), runs to the next two touch-downs and gives one pair (x_1, x_2); A is the
least-squares fit (with an intercept) of x_2 − x* on x_1 − x*. The gait is locally stable when every eigenvalue of A
is inside the unit circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synergy_cpg_biped.analysis import Policy, Stepper, _perturb, restore, snapshot
from synergy_cpg_biped.feedback import FeedbackWalker
from synergy_cpg_biped.walker import Walker

FloatArray = NDArray[np.float64]
RIGHT = 1
SECTION_CLEARANCE = 0.003
"""[m] right-sole clearance of the pre-impact section (the sole descends ≈0.5 mm per 2 ms control step here)."""


@dataclass(frozen=True)
class TouchdownMap:
    """Linearised stride-to-stride map on the right-touch-down section."""

    fixed_point: FloatArray
    """Section state x* (23 numbers, plus the held action and clock phase (5) under policy rate "learn")."""
    A: FloatArray
    """(n, n) least-squares Jacobian over the fitted coordinates (all but the body height)."""
    eigenvalues: NDArray[np.complex128]
    samples: int
    residual_rms: float
    stride_seconds: float
    """Median time between the last unperturbed right touch-downs."""
    stride_drift: float
    """max |x_k − x_{k−1}| over the three unperturbed sections around x* (0 for an exact periodic orbit)."""
    autonomous: bool

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        """Every eigenvalue strictly inside the unit circle."""
        return self.spectral_radius < 1.0


class _TouchdownStepper(Stepper):
    """:class:`Stepper` with the right touch-down as its section."""

    def __init__(self, w: Walker, policy: Policy) -> None:
        super().__init__(w, policy)
        if isinstance(w, FeedbackWalker):
            self.autonomous = True

    def clearance(self) -> float:
        w = self.w
        g = w.sole_ids[RIGHT]
        return float(w.data.geom_xpos[g][2] - w.model.geom_size[g][0])

    def to_touchdown(self, max_seconds: float = 3.0) -> FloatArray | None:
        """Step to the next right touch-down; the state where the sole's clearance last crossed
        :data:`SECTION_CLEARANCE` downwards before it (interpolated, see the module doc). None on a fall or
        time-out."""
        w = self.w
        prev_state, prev_h = self.state(), self.clearance()
        count = int(w.knees.touchdown_array[RIGHT])
        crossing: FloatArray | None = None
        for _ in range(round(max_seconds / w.dt_ctrl)):
            if not self.step():
                return None
            cur_state, cur_h = self.state(), self.clearance()
            if prev_h > SECTION_CLEARANCE >= cur_h:
                frac = (prev_h - SECTION_CLEARANCE) / (prev_h - cur_h)
                crossing = prev_state + frac * (cur_state - prev_state)
                if not self.autonomous:  # the clock and the held action are not interpolated
                    crossing[23:] = cur_state[23:]
            if int(w.knees.touchdown_array[RIGHT]) != count:
                return crossing if crossing is not None else cur_state
            prev_state, prev_h = cur_state, cur_h
        return None


def touchdown_map(w: Walker, policy: Policy, samples: int = 120, scale: float = 0.2, warm_strides: int = 20,
                  seed: int = 0, v0: float = 0.1, max_stride_change: float = 0.2,
                  search_strides: int = 20) -> TouchdownMap:
    """The linearised return map of a gait on the right-touch-down section (module doc). ``policy``: as
    :data:`synergy_cpg_biped.analysis.Policy`; for a :class:`FeedbackWalker` pass a map returning zeros (the walker
    applies its feedback itself). A sample whose stride differs from the gait's median by more than
    ``max_stride_change`` × it (an early touch-down of a stumbling foot: another event) is left out. Raises
    RuntimeError when the gait falls before the fixed point or too few perturbed strides reach the section."""
    rng = np.random.default_rng(seed)
    w.reset(v0=v0)
    st = _TouchdownStepper(w, policy)
    states, times, bases = [], [], []
    for k in range(warm_strides + search_strides + 2):
        x = st.to_touchdown()
        if x is None:
            raise RuntimeError(f"the gait fell before right touch-down {k + 1} (the map needs {warm_strides} to warm "
                               f"up and a regular stride pair within {search_strides} more)")
        states.append(x)
        times.append(w.time)
        bases.append((snapshot(w), st.held.copy(), st.count))
    periods = np.diff(times)
    stride = float(np.median(periods[warm_strides - 6:warm_strides]))
    # the fixed point: the first section after the warm-up whose next two strides are the gait's (no stumble)
    regular = [k for k in range(warm_strides - 1, warm_strides + search_strides)
               if np.all(np.abs(periods[k:k + 2] - stride) <= max_stride_change * stride)]
    if not regular:
        raise RuntimeError(f"no regular stride pair within {search_strides} strides after the warm-up")
    k0 = regular[0]
    (base, base_held, base_count), fixed = bases[k0], states[k0]
    drift = float(np.max(np.abs(np.diff(np.asarray(states[k0 - 1:k0 + 2]), axis=0))))
    dims = np.arange(1, fixed.size)
    before, after = [], []
    for _ in range(samples):
        restore(w, base)
        st.held, st.count = base_held.copy(), base_count
        _perturb(st, rng, scale)
        x1 = st.to_touchdown()
        t1 = w.time
        x2 = st.to_touchdown() if x1 is not None else None
        if x1 is None or x2 is None or abs(w.time - t1 - stride) > max_stride_change * stride:
            continue  # a fall, or a stumble: another touch-down event than the orbit's
        before.append(x1[dims])
        after.append(x2[dims])
    restore(w, base)
    if len(before) < dims.size + 2:
        raise RuntimeError(f"only {len(before)} of {samples} perturbed strides reached the next touch-down")
    b0 = np.asarray(before) - fixed[dims]
    a1 = np.asarray(after) - fixed[dims]
    design = np.hstack([b0, np.ones((b0.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(design, a1, rcond=None)
    A: FloatArray = np.asarray(coef[:-1].T, dtype=np.float64)
    resid = a1 - design @ coef
    eig: NDArray[np.complex128] = np.asarray(np.linalg.eigvals(A), dtype=np.complex128)
    return TouchdownMap(fixed, A, eig, len(before), float(np.sqrt(np.mean(resid ** 2))), stride, drift,
                        st.autonomous)
