"""pipeline.plots: legend entries only for series with data, the check save_figure records, and a rollout plot
whose title says what was measured."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D

from pipeline.artifacts import Rollout
from pipeline.plots import (
    LegendWithoutDataWarning,
    legend,
    legend_problems,
    plot_rollout,
    read_legend_check,
    rollout_title,
    save_figure,
)


def two_series() -> tuple[plt.Figure, plt.Axes]:
    fig, ax = plt.subplots()
    t = np.linspace(0.0, 1.0, 20)
    ax.plot(t, np.sin(t), label="CoM x")
    ax.plot(t, np.full_like(t, np.nan), label="ZMP x")
    ax.fill_between(t, 0, np.where(t > 2, 1.0, np.nan), label="stance")  # never in stance: no area
    falls = np.zeros_like(t, dtype=bool)
    ax.scatter(t[falls], t[falls], label="fell")  # no trial fell: no point
    ax.scatter(t[:2], t[:2], label="hits")
    ax.set_ylabel("x [m]")
    return fig, ax


def test_a_plain_legend_with_an_all_nan_series_is_caught(tmp_path: Path) -> None:
    fig, ax = two_series()
    ax.legend()
    problems = legend_problems(fig)
    assert problems == ["x [m]: 'ZMP x' has no finite data", "x [m]: 'stance' has no finite data",
                        "x [m]: 'fell' has no finite data"]
    with pytest.warns(LegendWithoutDataWarning) as record:
        save_figure(fig, tmp_path / "bad.png")
    assert [str(w.message) for w in record] == [f"bad.png: legend entry {p}" for p in problems]
    assert read_legend_check(tmp_path / "bad.png") == "; ".join(problems)


def test_the_helper_keeps_only_series_with_data_and_style_keys(tmp_path: Path) -> None:
    fig, ax = two_series()
    key = Line2D([], [], color="grey", ls=":", label="dotted: minimum over the frames")
    made = legend(ax, handles=[*ax.get_legend_handles_labels()[0], key])
    assert made is not None
    assert [t.get_text() for t in made.get_texts()] == ["CoM x", "hits", "dotted: minimum over the frames"]
    assert legend_problems(fig) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", LegendWithoutDataWarning)
        save_figure(fig, tmp_path / "good.png")
    assert read_legend_check(tmp_path / "good.png") == "ok"
    fig, ax = plt.subplots()
    ax.plot([0, 1], [np.nan, np.nan], label="nothing")
    assert legend(ax) is None and ax.get_legend() is None, "no entry left: no empty legend box"
    plt.close(fig)


def rollout(zmp: np.ndarray, margin: np.ndarray, fell: bool = False, **stats: float) -> Rollout:
    n = len(margin)
    names = ("a", "b")
    return Rollout(robot="hoap2", backend="mujoco-kinematic" if np.isnan(zmp).all() else "mujoco", joint_names=names,
                   time=np.arange(n) / 100.0, joint_pos=np.zeros((n, 2)), joint_target=np.zeros((n, 2)),
                   base_pos=np.zeros((n, 3)), base_quat=np.tile([1.0, 0, 0, 0], (n, 1)), com=np.zeros((n, 3)),
                   zmp=zmp, contacts=np.ones((n, 2), bool), support_margin=margin, reward=np.zeros(n), fell=fell,
                   summary_stats=dict(stats))


def test_rollout_title_says_what_was_measured(tmp_path: Path) -> None:
    margin = np.linspace(0.02, -0.025, 50)  # the CoM leaves the support polygon: 25 mm outside at the end
    kinematic = rollout(np.full((50, 2), np.nan), margin)
    title = rollout_title(kinematic)
    assert "balanced" not in title and "ZMP not measured" in title
    assert "CoM (static balance) inside the support polygon in 44% of frames, min margin -25 mm" in title
    plot_rollout(kinematic, tmp_path / "com_zmp.png")
    assert read_legend_check(tmp_path / "com_zmp.png") == "ok", "the all-NaN ZMP must not be in the legend"
    dynamic = rollout(np.zeros((50, 2)), margin, fell=True, fall_time_s=0.42)
    assert rollout_title(dynamic).startswith("hoap2 on mujoco: FELL at 0.42 s\nZMP inside the support polygon")
    upright = rollout(np.zeros((50, 2)), np.full(50, 0.01))
    assert "stayed up" in rollout_title(upright) and "100% of frames, min margin 10 mm" in rollout_title(upright)


def test_the_cpg_learning_curve_lists_falls_only_when_a_trial_fell(tmp_path: Path) -> None:
    from synergy_cpg_biped.plugin import plot_curve

    curve = np.linspace(0.0, 1.0, 30)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LegendWithoutDataWarning)
        plot_curve(curve, np.zeros(30, dtype=bool), tmp_path / "none.png")
        plot_curve(curve, curve > 0.9, tmp_path / "some.png")
    assert read_legend_check(tmp_path / "none.png") == read_legend_check(tmp_path / "some.png") == "ok"
