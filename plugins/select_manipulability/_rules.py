"""The rules of the ``manipulability`` selector: how M follows from the manipulability curves (Fig. 5.5) and Fig. 5.2.

Inputs shared by every rule, for candidates M = 1..M_max (``dims``): ``mean`` (C, d) the mean over the sampled
frames of the velocity reachable in each task variable with ``‖ẏ‖ ≤ 1`` using the first M features,
``low`` (C, d) its minimum over the frames, ``recon`` (C,) the reconstruction error [rad], ``min_rank`` (C,) the
smallest rank of J_f over the frames, and ``chosen`` (d,) the task variables the rule looks at.

* ``plateau`` (the default; dissertation sec. 5.4: "the manipulability in some direction starts to decrease
  around dimension 17. With this insight and the reconstruction error presented in Fig. 5.2, we selected 18").
  With an orthonormal nested basis the reachable velocity in a task variable, ``‖e_iᵀ J W_M‖``, can only grow
  with M (each feature adds ``(e_iᵀ J w_M)²`` to its square), so "starts to decrease" is read from M_max
  downwards: the gain of feature M in variable i is ``g_i(M) = (mean_i(M) − mean_i(M−1)) / mean_i(M_max)``
  (``mean_i(0) = 0``; a fraction of that variable's full reach, so CoM rows [m/s] and sole rows [rad/s]
  compare). ``M_plateau`` is the largest M with ``g_i(M) > growth_tolerance`` for some chosen variable i: the
  last feature that still makes some direction grow; every later feature adds at most ``growth_tolerance`` to
  every direction, so the curves are flat from M_plateau on, and dropping feature M_plateau is where, read
  from the right, the manipulability in some direction starts to decrease (1 when no feature gains that
  much). ``M_recon`` is the smallest M with reconstruction error ≤ ``recon_tolerance`` [rad], ``M_rank`` the
  smallest M with J_f of full row rank d on every frame. M = max(M_plateau, M_recon, M_rank).
* ``threshold`` (the rule before issue #22): the smallest M whose reconstruction error is ≤ ``recon_tolerance``,
  whose mean manipulability in every chosen variable reaches ``manipulability_fraction`` of its M_max value,
  and whose J_f has full row rank on every frame; M_max when no candidate meets it.
* ``fixed``: M = ``fixed_dims`` (e.g. the dissertation's 18), with the same evidence reported.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]
Ints = NDArray[np.int64]

DISSERTATION_DIMS = {"squat": 18}
"""M the dissertation chose per task (sec. 5.4), for comparison in the rule text."""


def feature_gains(mean: Vec) -> Vec:
    """(C, d) g_i(M): what feature M adds to each variable's mean manipulability, as a fraction of its M_max value."""
    full = np.maximum(mean[-1], 1e-300)
    return np.asarray(np.diff(mean, axis=0, prepend=np.zeros((1, mean.shape[1]))) / full)


def plateau_dims(mean: Vec, chosen: NDArray[np.bool_], tolerance: float) -> tuple[int, int, float]:
    """(M_plateau, the chosen variable whose gain set it (index into the chosen ones), that gain); see the module."""
    gains = feature_gains(mean)[:, chosen]
    growing = np.flatnonzero((gains > tolerance).any(axis=1))
    if growing.size == 0:
        return 1, int(np.argmax(gains[0])), float(gains[0].max())
    k = int(growing[-1])
    return k + 1, int(np.argmax(gains[k])), float(gains[k].max())


def plateau_rule(dims: Ints, mean: Vec, recon: Vec, min_rank: Ints, d: int, chosen: NDArray[np.bool_],
                 labels: tuple[str, ...], growth_tolerance: float, recon_tolerance: float) -> tuple[int, str]:
    """The ``plateau`` rule's M and its text (the numbers behind each of M_plateau, M_recon, M_rank)."""
    names = [lab for lab, c in zip(labels, chosen, strict=True) if c]
    first = int(dims[0])
    m_plat, which, gain = plateau_dims(mean, chosen, growth_tolerance)
    m_plat += first - 1
    m_recon = _first(dims, recon <= recon_tolerance)
    m_rank = _first(dims, min_rank >= d)
    m = max(m_plat, m_recon or int(dims[-1]), m_rank or int(dims[-1]))
    later = feature_gains(mean)[m_plat - first + 1:, chosen]
    text = (f"plateau rule (dissertation sec. 5.4): M = max(M_plateau, M_recon, M_rank) over {first}..{int(dims[-1])}"
            f"; M_plateau = the last feature that adds more than {growth_tolerance:g} x its M = {int(dims[-1])} value "
            f"to the mean manipulability (reachable task velocity with |dy| <= 1, mean over the sampled frames) of "
            f"some one of {names}: M_plateau = {m_plat} (it adds {gain:.3f} in {names[which]}")
    text += (f"; later features add at most {later.max():.3f})" if later.size else ")")
    text += (f"; M_recon = {_or_none(m_recon)} (smallest M with reconstruction error <= {recon_tolerance:g} rad)"
             f"; M_rank = {_or_none(m_rank)} (J_f of full row rank {d} on every frame)"
             f": chosen M = {m} (reconstruction error {recon[m - first]:.4g} rad)")
    return m, text


def threshold_rule(dims: Ints, mean: Vec, recon: Vec, min_rank: Ints, d: int, chosen: NDArray[np.bool_],
                   labels: tuple[str, ...], fraction: float, recon_tolerance: float, low: Vec) -> tuple[int, str]:
    """The ``threshold`` rule's M and its text with its thresholds and the numbers behind the choice."""
    ratio = mean[:, chosen] / np.maximum(mean[-1, chosen], 1e-300)
    ok_man = np.all(ratio >= fraction - 1e-12, axis=1)
    ok_rec = recon <= recon_tolerance
    ok_rank = min_rank >= d
    ok = ok_man & ok_rec & ok_rank
    names = [lab for lab, c in zip(labels, chosen, strict=True) if c]
    rule = (f"threshold rule: smallest M in {int(dims[0])}..{int(dims[-1])} with reconstruction error <= "
            f"{recon_tolerance:g} rad, mean manipulability (reachable task velocity with |dy| <= 1, mean over the "
            f"sampled frames) in every one of {names} >= {fraction:g} x its value at M = {int(dims[-1])}, and J_f of "
            f"full row rank {d} on every frame")
    k, why = (int(np.argmax(ok)), "chosen") if ok.any() else (len(dims) - 1, "no candidate meets the rule; took M_max")
    m = int(dims[k])
    worst = int(np.argmin(ratio[k]))
    text = (f"{rule}: {why} M = {m} (reconstruction error {recon[k]:.4g} rad, worst manipulability ratio "
            f"{ratio[k, worst]:.3f} in {names[worst]}, min over frames {low[k, chosen][worst]:.4g}, min rank "
            f"{int(min_rank[k])})")
    if k > 0:
        j = k - 1
        fails = [f for f, bad in (("reconstruction", not ok_rec[j]), ("manipulability", not ok_man[j]),
                                  ("rank", not ok_rank[j])) if bad]
        bad_dir = int(np.argmin(ratio[j]))
        text += (f"; M = {int(dims[j])} fails on {' and '.join(fails) or 'nothing'} (reconstruction error "
                 f"{recon[j]:.4g} rad, manipulability ratio {ratio[j, bad_dir]:.3f} in {names[bad_dir]}, rank "
                 f"{int(min_rank[j])})")
    return m, text


def fixed_rule(dims: Ints, mean: Vec, recon: Vec, min_rank: Ints, d: int, m: int) -> tuple[int, str]:
    """M = ``m`` as configured, with its reconstruction error, manipulability ratio and rank in the text."""
    k = m - int(dims[0])
    ratio = mean[k] / np.maximum(mean[-1], 1e-300)
    text = (f"fixed rule: M = {m} as configured (reconstruction error {recon[k]:.4g} rad, smallest manipulability "
            f"ratio to M = {int(dims[-1])} {ratio.min():.3f}, min rank {int(min_rank[k])} of {d})")
    return m, text


def _first(dims: Ints, ok: NDArray[np.bool_]) -> int | None:
    return int(dims[int(np.argmax(ok))]) if ok.any() else None


def _or_none(m: int | None) -> str:
    return "none (no candidate; M_max)" if m is None else str(m)
