"""``recon_error.png``: RMS reconstruction error against the number of features (cf. dissertation Fig. 5.2)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from pipeline.plots import legend, save_figure

THRESHOLDS_DEG = (1.0, 0.5)
FLOOR_DEG = 1e-3
MARGINS = {"left": 0.1, "right": 0.98, "bottom": 0.11, "top": 0.93}
"""The axes' place in the figure, fixed: ``tight_layout`` measured every text to place them, a full draw of the
figure before the one that saves it (0.1-0.2 CPU s of a batch's dataset step, which runs alone once every clip is
back; issue #24)."""


def plot_recon_error(curves: Mapping[str, NDArray[np.float64]], path: Path, title: str) -> Path:
    """One line per curve (errors [rad] for m = 1..M), in degrees on a log axis (floor 0.001°), 1° and 0.5° marked."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    fig.subplots_adjust(**MARGINS)
    for label, errors in curves.items():
        m = np.arange(1, len(errors) + 1)
        ax.semilogy(m, np.maximum(np.degrees(errors), FLOOR_DEG), marker="o", ms=3, label=label)
    for threshold in THRESHOLDS_DEG:
        ax.axhline(threshold, color="k", lw=0.8, ls="--" if threshold == 1.0 else ":")
        ax.annotate(f"{threshold:g}°", (1.0, threshold), textcoords="offset points", xytext=(2, 2), fontsize=8)
    ax.set_xlabel("number of features m")
    ax.set_ylabel("RMS reconstruction error [deg]")
    ax.set_ylim(bottom=max(FLOOR_DEG * 0.7, ax.get_ylim()[0]))
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, which="both", alpha=0.3)
    legend(ax)
    ax.set_title(title)
    return save_figure(fig, path, dpi=100)
