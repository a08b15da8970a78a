"""Plots a person would rather look at than read (matplotlib, Agg backend, PNG), and the helpers every plot uses.

:func:`legend` adds legend entries only for the series with finite data; :func:`save_figure` checks that every
legend entry of a figure has data (:func:`legend_problems`), writes the PNG with the check's result in its
metadata (key :data:`LEGEND_CHECK_KEY`, read back by :func:`read_legend_check`) and closes the figure.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import Collection, PathCollection
from matplotlib.container import Container
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pipeline.artifacts import Motion, Rollout

LEGEND_CHECK_KEY = "synergy-legend-check"
"""PNG text key written by :func:`save_figure`: "ok", or the entries without data joined by "; "."""


class LegendWithoutDataWarning(UserWarning):
    """A figure was saved with a legend entry whose series has no finite data (it names the entry)."""


def _finite(*arrays: Any) -> bool:
    try:
        values = [np.asarray(a, dtype=float) for a in arrays]
    except (TypeError, ValueError):
        return True  # categorical or date data: not ours to judge
    if any(v.size == 0 for v in values):
        return False
    if len(values) == 2 and values[0].shape == values[1].shape:
        return bool(np.any(np.isfinite(values[0]) & np.isfinite(values[1])))
    return all(bool(np.any(np.isfinite(v))) for v in values)


def has_data(artist: Artist | Container) -> bool:
    """Whether ``artist`` draws something: a line with a finite point, a filled area or scatter with a finite
    vertex, a patch, or a container (bars) with a member that has data."""
    if isinstance(artist, Container):
        return any(has_data(a) for a in artist if isinstance(a, Artist | Container))
    if isinstance(artist, Line2D):
        return _finite(artist.get_xdata(), artist.get_ydata())
    if isinstance(artist, PathCollection):  # scatter: the data are the offsets, the path is the marker
        offsets = np.asarray(artist.get_offsets(), dtype=float).reshape(-1, 2)
        return _finite(offsets[:, 0], offsets[:, 1])
    if isinstance(artist, Collection):  # fill_between and other polygons: the data are the paths
        return any(_finite(path.vertices) for path in artist.get_paths())
    if isinstance(artist, Patch):
        return _finite(artist.get_path().vertices)
    return True


def _series(ax: Axes) -> list[Artist | Container]:
    return [*ax.lines, *ax.collections, *ax.patches, *ax.containers]


def legend(ax: Axes, handles: Iterable[Artist] | None = None, **kw: Any) -> Legend | None:
    """``ax.legend`` of the labelled series of ``ax`` (or ``handles``) that have data; style keys (artists not on
    any axes, e.g. ``Line2D([], [], ls=":")`` explaining a line style) are kept. None, and no legend, when no
    entry is left."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    kept = [h for h in handles if getattr(h, "axes", None) is None or has_data(h)]
    if not kept:
        return None
    return ax.legend(handles=kept, **kw)


def _label(artist: Artist | Container) -> str:
    return str(artist.get_label())


def legend_problems(fig: Figure) -> list[str]:
    """Each legend entry of ``fig`` whose series (same label, on the legend's axes) all lack finite data, as
    ``"<axes y label>: <entry>"``. Entries that match no series are style keys and pass."""
    legends: list[tuple[Legend, list[Axes]]] = [(lg, list(fig.axes)) for lg in fig.legends]
    legends += [(lg, [ax]) for ax in fig.axes if (lg := ax.get_legend()) is not None]
    problems = []
    for lg, axes in legends:
        series = [a for ax in axes for a in _series(ax)]
        for text in lg.get_texts():
            label = text.get_text()
            same = [a for a in series if _label(a) == label]
            if same and not any(has_data(a) for a in same):
                where = axes[0].get_ylabel() or axes[0].get_title() or "axes"
                problems.append(f"{where}: {label!r} has no finite data")
    return problems


def save_figure(fig: Figure, path: Path, dpi: int = 100) -> Path:
    """Check ``fig``'s legends (a :class:`LegendWithoutDataWarning` per bad entry), save it as a PNG whose
    metadata records the check, close it; return ``path``."""
    problems = legend_problems(fig)
    for problem in problems:
        warnings.warn(f"{Path(path).name}: legend entry {problem}", LegendWithoutDataWarning, stacklevel=2)
    fig.savefig(path, dpi=dpi, metadata={LEGEND_CHECK_KEY: "; ".join(problems) or "ok"})
    plt.close(fig)
    return Path(path)


def read_legend_check(path: Path) -> str | None:
    """The :data:`LEGEND_CHECK_KEY` text of a PNG written by :func:`save_figure`; None for any other PNG."""
    from PIL import Image

    with Image.open(path) as image:
        value = image.info.get(LEGEND_CHECK_KEY)
    return None if value is None else str(value)


def _margin_summary(margin_mm: np.ndarray, what: str) -> str:
    finite = np.isfinite(margin_mm)
    if not finite.any():
        return f"{what} margin not measured (no foot on the ground)"
    inside = float(np.mean(np.nan_to_num(margin_mm, nan=-1.0) >= 0.0))
    return f"{what} inside the support polygon in {inside:.0%} of frames, min margin {np.nanmin(margin_mm):.0f} mm"


def rollout_title(rollout: Rollout) -> str:
    """What the rollout measured, in words: a kinematic replay (no ZMP, static CoM margin) or a simulation
    (stayed up or fell, ZMP margin); never "balanced" on the strength of a margin that went negative."""
    margin = rollout.support_margin * 1000
    if not np.any(np.isfinite(rollout.zmp)):
        return (f"{rollout.robot}, kinematic replay ({rollout.backend}): ZMP not measured (no dynamics)\n"
                + _margin_summary(margin, "CoM (static balance)"))
    fall = rollout.summary_stats.get("fall_time_s")
    state = f"FELL at {fall:.2f} s" if rollout.fell and isinstance(fall, int | float) else \
        "FELL" if rollout.fell else "stayed up"
    return f"{rollout.robot} on {rollout.backend}: {state}\n" + _margin_summary(margin, "ZMP")


def plot_rollout(rollout: Rollout, path: Path) -> Path:
    """CoM and ZMP over time (x, y) and the margin inside the support polygon: the ZMP's in a simulation, the
    CoM's (static balance) in a kinematic replay, whose ZMP is not measured and so is neither drawn nor listed."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = rollout.time
    kinematic = not np.any(np.isfinite(rollout.zmp))
    for ax, i, label in ((axes[0], 0, "x"), (axes[1], 1, "y")):
        ax.plot(t, rollout.com[:, i], label=f"CoM {label}")
        ax.plot(t, rollout.zmp[:, i], label=f"ZMP {label}", alpha=0.8)
        ax.set_ylabel(f"{label} [m]")
        legend(ax, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[2].plot(t, rollout.support_margin * 1000)
    axes[2].axhline(0.0, color="k", lw=0.8)
    axes[2].set_ylabel("CoM margin [mm]\n(static)" if kinematic else "ZMP margin [mm]")
    axes[2].set_xlabel("time [s]")
    axes[2].grid(True, alpha=0.3)
    fig.suptitle(rollout_title(rollout), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def plot_markers(motion: Motion, path: Path, max_markers: int = 12) -> Path:
    """Marker heights over time, plus a top view of the trajectories."""
    fig, (ax_z, ax_xy) = plt.subplots(1, 2, figsize=(11, 4.5))
    t = np.arange(motion.markers.shape[0]) / motion.rate
    step = max(1, len(motion.labels) // max_markers)
    for k in range(0, len(motion.labels), step):
        ax_z.plot(t, motion.markers[:, k, 2], label=motion.labels[k], lw=1)
        ax_xy.plot(motion.markers[:, k, 0], motion.markers[:, k, 1], lw=0.8)
    ax_z.set_xlabel("time [s]")
    ax_z.set_ylabel("height z [m]")
    legend(ax_z, fontsize=7, ncol=2)
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("top view")
    fig.suptitle(f"{motion.source.get('file', 'motion')}: {len(motion.labels)} points, "
                 f"{motion.markers.shape[0]} frames @ {motion.rate:g} Hz")
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)
