"""squat.png: CoM and ZMP over time, and the joint pattern of the robot against the demonstration."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from pipeline.artifacts import Rollout
from pipeline.errors import RobotError
from pipeline.plots import legend, save_figure
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

def plot_joints(robot: Robot) -> tuple[str, ...]:
    """The joints of the depth panel: robot.toml ``[tasks.squat] plot_joints``, else the right leg, the waist and the
    right arm (``[groups]``)."""
    declared = robot.description.tasks.get("squat", {}).get("plot_joints")
    if declared is None:
        return (*robot.joint_group("right_leg"), *robot.joint_group("waist"), *robot.joint_group("right_arm"))
    if not isinstance(declared, list) or not set(declared) <= set(robot.joint_names):
        raise RobotError(f"{robot.description.toml}: [tasks.squat] plot_joints must list joints of the robot "
                         f"({', '.join(robot.joint_names)}); got {declared!r}", key="tasks.squat.plot_joints")
    return tuple(declared)


def plot_squat(rollout: Rollout, height: Vec, robot_table: Vec, demo_table: Vec | None, path: Path,
               shown: Sequence[str]) -> Path:
    """Four panels: CoM height above the soles; CoM and ZMP x, y; ZMP margin; the joints ``shown`` vs squat depth."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 11))
    t = rollout.time
    stats = rollout.summary_stats
    axes[0].plot(t, height * 1000)
    axes[0].set_ylabel("CoM above soles [mm]")
    for i, axis in enumerate("xy"):
        axes[1].plot(t, rollout.com[:, i] * 1000, label=f"CoM {axis}")
        axes[1].plot(t, rollout.zmp[:, i] * 1000, label=f"ZMP {axis}", alpha=0.7)
    axes[1].set_ylabel("CoM, ZMP position [mm]")
    legend(axes[1], fontsize=7, ncol=4)
    axes[2].plot(t, rollout.support_margin * 1000)
    axes[2].axhline(0.0, color="k", lw=0.8)
    axes[2].set_ylabel("ZMP margin [mm]")
    axes[2].set_xlabel("time [s]")
    s = np.linspace(0, 1, len(robot_table))
    for k, name in enumerate(n for n in shown if n in rollout.joint_names):
        j = rollout.joint_names.index(name)
        line, = axes[3].plot(s, robot_table[:, j], label=name, color=f"C{k}")
        if demo_table is not None:
            axes[3].plot(s, demo_table[:, j], ls="--", color=line.get_color())
    axes[3].set_xlabel("squat depth s (0 standing, 1 deepest)")
    axes[3].set_ylabel("joint change [rad]")
    keys = [Line2D([], [], color="grey", label="solid: robot")]
    if demo_table is not None:
        keys.append(Line2D([], [], color="grey", ls="--", label="dashed: demonstration"))
    legend(axes[3], handles=[*axes[3].get_legend_handles_labels()[0], *keys], fontsize=7, ncol=3)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    corr = stats.get("demonstration_correlation")
    fig.suptitle(f"squat in {stats.get('mode')} space (M = {stats.get('dims')}): CoM lowered "
                 f"{stats.get('com_lowering_pct', float('nan')):.1f} %, min ZMP margin "
                 f"{stats.get('min_zmp_margin_mm', float('nan')):.1f} mm"
                 + (f", r(demo) = {corr:.2f}" if corr is not None else ""), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)
