"""Plots of the punch run: learning curve (Fig. 4.5), learned CoM policy (Fig. 4.6), CoM reference (Fig. 4.10)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from pipeline.plots import legend, save_figure
from plugins.punch.env import StepRecord
from plugins.punch.training import GRID_HIGHS, GRID_LOWS, make_grid

Vec = NDArray[np.float64]


def plot_learning_curve(curve: Vec, momentum: Vec, path: Path, window: int = 50,
                        evaluations: list[tuple[int, float, bool]] | None = None, baseline: float | None = None,
                        target_ratio: float = 2.3) -> Path:
    """Return and ball momentum per episode (Fig. 4.5), with the mean policy's periodic evaluations, the
    CoM-held-still baseline and the target ``target_ratio`` × baseline when given.

    The running mean spans ``window`` episodes, shortened to a fifth of a short run (so a 30-episode demo still
    shows one); the legends sit to the right of the axes, never over the data."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    window = max(2, min(window, len(curve) // 5))
    for ax, y, label in ((axes[0], curve, "return"), (axes[1], momentum, "ball momentum [kg·m/s]")):
        ax.plot(y, lw=0.6, alpha=0.5, label="per episode")
        if len(y) >= window:
            ax.plot(np.arange(window - 1, len(y)), np.convolve(y, np.ones(window) / window, "valid"),
                    label=f"{window}-episode mean")
        ax.set_ylabel(label)
    if evaluations:
        e = np.array([(k, m) for k, m, _ in evaluations])
        n = len(e)
        what = f"mean policy ({n} evaluations)" if n > 1 else f"mean policy (1 evaluation, episode {int(e[0, 0])})"
        axes[1].plot(e[:, 0], e[:, 1], "o-" if n > 1 else "o", ms=3 if n > 1 else 6, color="k", label=what)
    if baseline:
        axes[1].axhline(baseline, color="grey", ls=":", label="CoM held still")
        axes[1].axhline(target_ratio * baseline, color="green", ls="--", label=f"×{target_ratio:g} (target)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        legend(ax, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    axes[1].set_xlabel("episode")
    fig.suptitle(f"learning: {len(curve)} episodes", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_policy(theta: Vec, path: Path) -> Path:
    """The mean CoM speed μ(x, t) [m/s] over the (CoM x, t) grid."""
    grid = make_grid()
    xs = np.linspace(GRID_LOWS[0], GRID_HIGHS[0], 60)
    ts = np.linspace(GRID_LOWS[1], GRID_HIGHS[1], 80)
    mu = np.array([[float(grid(np.array([x, t])) @ theta) for t in ts] for x in xs])
    fig, ax = plt.subplots(figsize=(7, 5))
    lim = max(float(np.abs(mu).max()), 1e-6)
    im = ax.pcolormesh(ts, xs, mu, cmap="coolwarm", vmin=-lim, vmax=lim, shading="auto")
    fig.colorbar(im, ax=ax, label="mean CoM speed along the line [m/s]")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("CoM x (normalised)")
    ax.set_title("learned CoM policy μ(x, t)")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def plot_com_reference(record: StepRecord, path: Path) -> Path:
    """The CoM reference against the CoM MuJoCo measured (x, y), the ZMP along the line, the ball's speed."""
    t = np.array(record.t)
    com, ref = np.array(record.com), np.array(record.com_ref)
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, (ax, label) in enumerate(zip(axes[:2], ("x", "y"), strict=True)):
        ax.plot(t, (ref[:, i] - ref[0, i]) * 1000, label=f"reference CoM {label}")
        ax.plot(t, (com[:, i] - com[0, i]) * 1000, label=f"actual CoM {label} (MuJoCo)")
        ax.set_ylabel(f"Δ{label} [mm]")
        ax.grid(True, alpha=0.3)
        legend(ax, loc="upper left")
    axes[2].plot(t, np.array(record.zmp_line) * 1000, label="measured ZMP (sole contact forces)")
    objective = np.array(record.zmp_objective)
    if np.any(np.isfinite(objective)):
        axes[2].plot(t, objective * 1000, label="objective ZMP (closed loop, eq. 4.10)")
    axes[2].set_ylabel("ZMP along the line [mm]")
    axes[2].grid(True, alpha=0.3)
    legend(axes[2], loc="upper left")
    axes[3].plot(t, record.ball_speed)
    axes[3].set_ylabel("|v_ball| [m/s]")
    axes[3].set_xlabel("t [s]")
    axes[3].grid(True, alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
