"""``manipulability`` selector: choose the feature-space size M from the feature Jacobian's manipulability.

For each candidate M (1..M_max, the first M columns of the basis W), on frames sampled evenly along the
demonstration, the feature Jacobian ``J_f = J W_M`` (eq. 5.6) of the configured task gives the task velocity
reachable in each task variable with ``‖ẏ‖ ≤ 1`` (eq. 5.9–5.11, the Fig. 5.5 quantity; see
:mod:`pipeline.control.feature_space`). J is the task Jacobian over the joints with the base held still, as
in eq. 5.4 and 5.6. The per-frame values are averaged (and their minimum kept) over the frames.

The rule (``rule`` in the config, thresholds too; :mod:`plugins.select_manipulability._rules` defines each precisely):

* ``"plateau"`` (default), the dissertation's criterion (sec. 5.4, Fig. 5.5 with Fig. 5.2): M is where the
  manipulability curves stop growing -- the last feature that adds more than ``growth_tolerance`` of some task
  variable's full reach -- but no fewer features than reconstruct the demonstration within ``recon_tolerance``
  [rad] or give J_f full row rank on every frame. Fig. 5.5 plots every task variable, so by default it looks at
  all of them (``directions = None``).
* ``"threshold"``: the smallest M with reconstruction error <= ``recon_tolerance``, every selected direction's
  mean manipulability >= ``manipulability_fraction`` of its M_max value (CoM rows by default) and full rank.
* ``"fixed"``: M = ``fixed_dims``.
* ``"held"`` (the punch's; :mod:`plugins.select_manipulability._held`): M = max(M_recon, M_held), the
  reconstruction with the task's moved variables still reachable alone with its held ones held; no completion.
* ``"task"`` (default): the task's own rule (:attr:`pipeline.control.tasks.TaskDefinition.rule`: plateau for the
  squat, held for the punch).

A task that keeps joints outside the space (the punch's arm, ``TaskDefinition.outside``) is selected on the basis
without their rows, re-orthonormalised in feature order, as its controller uses it; M counts those columns and
the reconstruction error is over the space's joints.

Then, with ``complete`` (default on), the space is completed with the joint motions the task needs as it is
executed and W_M lacks (:mod:`plugins.select_manipulability._completion`): each task variable's reach with the
others held (the squat moves the CoM and holds the soles still and level) is compared with joint space's, and the
needed directions outside W_M are appended, most needed first, up to the last one that adds more than
``growth_tolerance`` of some variable's joint-space reach. The FeatureSpace's ``dims`` is then M + k and its
components [W_M, c_1..c_k]; ``candidate_dims``, ``manipulability`` and ``recon_error`` stay the basis's.

The FeatureSpace's ``rule`` states the rule, its thresholds, the completion and the numbers behind the choice.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline import hookimpl
from pipeline.artifacts import FeatureBasis, FeatureSpace, RobotTrajectory
from pipeline.errors import ConfigError, InputError
from pipeline.option_checks import check_ranges
from pipeline.stages import Selector, StageContext
from plugins.select_manipulability._held import held_curves, held_rule, restrict_basis, space_recon
from plugins.select_manipulability._rules import DISSERTATION_DIMS, fixed_rule, plateau_rule, threshold_rule

if TYPE_CHECKING:  # the tasks and the model pull Pinocchio and MuJoCo: imported where they are used
    from pipeline.control.tasks import TaskDefinition
    from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


RULE_DIRECTIONS = {"plateau": (), "threshold": ("com_*",), "fixed": (), "held": ()}
"""Task variables each rule looks at when ``directions`` is None (held: the task's ``moved`` ones)."""


@dataclass(frozen=True)
class ManipulabilitySelectorConfig:
    rule: Literal["task", "plateau", "threshold", "fixed", "held"] = "task"
    """How M is chosen (module docstring): the task's own rule (``task``: plateau for the squat, held for the
    punch), where the manipulability stops growing (the dissertation's), the thresholds of
    ``manipulability_fraction``, ``fixed_dims``, or the reconstruction with the moved variables reachable (held)."""
    task: str = "squat"
    """Task whose Jacobian is used (:data:`pipeline.control.tasks.TASKS`)."""
    frames: int = 50
    """Number of demonstration frames, evenly spaced over all trajectories, at which J_f is evaluated."""
    max_dims: int = 0
    """Largest candidate M; 0 takes every column of the basis."""
    recon_tolerance: float = 0.01
    """[rad] the chosen M reconstructs the demonstration with at most this RMS error (plateau, threshold)."""
    growth_tolerance: float = 0.05
    """plateau: a feature adding more than this fraction of a direction's M_max manipulability still counts as
    growth (0.05: one of 21 features adding more than about its even share, 1/21). Also the completion's (any rule,
    with ``complete``): a needed direction adding more than this fraction of a variable's joint-space held reach
    is added."""
    manipulability_fraction: float = 0.65
    """threshold: the chosen M reaches this fraction of M_max's mean manipulability in every selected direction."""
    fixed_dims: int = 18
    """fixed: the M taken (default the dissertation's 18 for the squat)."""
    directions: tuple[str, ...] | None = None
    """Task variables the manipulability condition applies to (glob patterns on task labels); () for all; None for
    the rule's own: all for plateau (Fig. 5.5 plots every task variable), the CoM rows for threshold."""
    complete: bool = True
    """Append the joint motions the task needs with its other variables held and W_M lacks (module docstring);
    false: the rule's W_M alone (e.g. the dissertation's M = 18 with rule = "fixed")."""
    plot: bool = True
    """Write manipulability.png (Fig. 5.5 style) beside the artifact."""

    def __post_init__(self) -> None:
        check_ranges(self, at_least_one=("frames", "fixed_dims"), nonnegative=("max_dims", "recon_tolerance"),
                     fraction=("manipulability_fraction",))
        if not 0 <= self.growth_tolerance < 1:
            rule = "use 0 <= growth_tolerance < 1 (default 0.05)"
            raise ConfigError(f"growth_tolerance = {self.growth_tolerance} but it is a fraction of a direction's full "
                              f"manipulability; {rule}", key="growth_tolerance", value=self.growth_tolerance, rule=rule)


class ManipulabilitySelector(Selector):
    """Choose M from the manipulability of J·W_M along the demonstration and the reconstruction error."""

    name = "manipulability"
    version = "0.1.0"
    Config = ManipulabilitySelectorConfig
    config: ManipulabilitySelectorConfig
    notable_defaults = ("task", "rule")

    def select(self, basis: FeatureBasis, trajectories: Sequence[RobotTrajectory],
               ctx: StageContext) -> FeatureSpace:
        from pipeline.control.tasks import get_task

        cfg = self.config
        robot = ctx.robot
        task = get_task(cfg.task, robot)
        rule_name = task.rule if cfg.rule == "task" else cfg.rule
        w, offset = _basis_in_robot_order(basis, robot)
        n, available = w.shape
        if available > n:
            raise InputError(f"[select] the basis has M = {available} features but only n = {n} joints; a linear "
                             "basis of joint motion has at most n columns, refit it", dims=available, joints=n)
        qs = sample_configurations(trajectories, robot, cfg.frames)  # checks the trajectories first
        outside = task.outside_joints(robot)
        inside = np.array([j not in outside for j in robot.joint_names])
        recon = np.asarray(basis.recon_error, dtype=float)
        if outside:  # the basis as the task's controller uses it (plugins.select_manipulability._held)
            w, _ = restrict_basis(w, inside)
            recon = space_recon(np.vstack([t.joint_pos for t in trajectories]), offset, w, inside)
            available = w.shape[1]
        m_max = _check_config(cfg, rule_name, available, n)
        dims = np.arange(1, m_max + 1)
        per, ranks = feature_manipulability(robot, task, w, qs, dims.tolist())
        labels = task.function(robot, qs[0]).labels
        recon = recon[:m_max]
        mean, low = per.mean(axis=0), per.min(axis=0)
        if rule_name == "held":
            executed = [task.executed_state(robot, q) for q in qs]
            moved = _directions(executed[0].labels, cfg.directions if cfg.directions is not None else task.moved)
            held_mean, held_low, free, whole = held_curves([e.joint_jacobian for e in executed], w, inside,
                                                           dims.tolist(), ~moved)
            m, rule = held_rule(dims, held_mean, held_low, recon, free, whole, executed[0].labels, moved,
                                cfg.growth_tolerance, cfg.recon_tolerance)
        else:
            patterns = RULE_DIRECTIONS[rule_name] if cfg.directions is None else cfg.directions
            chosen = _directions(labels, patterns)
            m, rule = apply_rule(dims, mean, recon, ranks.min(axis=0), len(labels), chosen, labels, cfg, low,
                                 rule_name)
        if outside:
            rule += (f"; the basis without the joints the task keeps outside the space ({', '.join(outside)}), "
                     f"re-orthonormalised in feature order: {available} of its {basis.components.shape[1]} features "
                     "add a direction")
        if DISSERTATION_DIMS.get(cfg.task):
            rule += f"; the dissertation chose M = {DISSERTATION_DIMS[cfg.task]} for this task (sec. 5.4)"
        components = w[:, :m]
        if cfg.complete and rule_name != "held":
            from plugins.select_manipulability._completion import complete, completion_text

            executed = [task.executed_state(robot, q) for q in qs]
            completion = complete([state.joint_jacobian for state in executed], components, cfg.growth_tolerance)
            rule += completion_text(completion, executed[0].labels, robot.joint_names, m, cfg.growth_tolerance)
            components = np.hstack([components, completion.directions])
        space = FeatureSpace(method=basis.method, task=cfg.task, joint_names=robot.joint_names, task_labels=labels,
                             dims=components.shape[1], components=components, offset=offset, candidate_dims=dims,
                             manipulability=mean, recon_error=recon, rule=rule)
        path = ctx.extra_path("manipulability.png") if cfg.plot else None
        if path is not None:
            plot_manipulability(space, low, path, m)
        return space


def _check_config(cfg: ManipulabilitySelectorConfig, rule: str, available: int, n: int) -> int:
    """M_max after checking the config (its rule resolved to ``rule``) against a basis of ``available`` features over
    n joints."""
    if rule not in RULE_DIRECTIONS:
        raise InputError(f"[select] unknown rule {cfg.rule!r}; rules: task, {', '.join(RULE_DIRECTIONS)}",
                         rule=cfg.rule)
    m_max = available if cfg.max_dims == 0 else cfg.max_dims
    if not 1 <= m_max <= available:
        raise InputError(f"[select] max_dims = {cfg.max_dims} but the basis has {available} features (n = {n} "
                         f"joints); use 1..{available}, or 0 for all", max_dims=cfg.max_dims)
    if rule == "fixed" and not 1 <= cfg.fixed_dims <= m_max:
        raise InputError(f"[select] rule = \"fixed\" with fixed_dims = {cfg.fixed_dims} but the candidates are "
                         f"1..{m_max}; use a fixed_dims in that range", fixed_dims=cfg.fixed_dims)
    return m_max


def _basis_in_robot_order(basis: FeatureBasis, robot: Robot) -> tuple[Vec, Vec]:
    names = tuple(basis.joint_names)
    if set(names) != set(robot.joint_names):
        missing = sorted(set(robot.joint_names) - set(names))
        extra = sorted(set(names) - set(robot.joint_names))
        raise InputError(f"[select] the basis rows are joints {names[:3]}... which do not match robot "
                         f"{robot.name!r} (missing {missing}, unknown {extra}); fit the basis on this robot's "
                         "trajectories or set [run] robot", missing=missing, unknown=extra)
    order = [names.index(j) for j in robot.joint_names]
    return np.asarray(basis.components[order], dtype=float), np.asarray(basis.offset[order], dtype=float)


def sample_configurations(trajectories: Sequence[RobotTrajectory], robot: Robot, frames: int) -> list[Vec]:
    """``frames`` configurations (Pinocchio q) evenly spaced over all frames of ``trajectories``."""
    if not trajectories:
        raise InputError("[select] no demonstration trajectories: the manipulability is evaluated along the "
                         "retargeted demonstration; run the retarget stage or pass trajectories as inputs")
    for i, traj in enumerate(trajectories):
        if traj.robot != robot.name or tuple(traj.joint_names) != robot.joint_names:
            raise InputError(f"[select] trajectory {i} is for robot {traj.robot!r} with joints "
                             f"{traj.joint_names[:3]}...; the run's robot is {robot.name!r}", trajectory=i)
    index = [(i, t) for i, traj in enumerate(trajectories) for t in range(traj.n_frames)]
    if not index:
        raise InputError("[select] the demonstration trajectories have no frames")
    picks = np.unique(np.linspace(0, len(index) - 1, min(frames, len(index))).round().astype(int))
    qs = []
    for k in picks:
        i, t = index[k]
        traj = trajectories[i]
        qs.append(robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
    return qs


def feature_manipulability(robot: Robot, task: TaskDefinition, basis: ArrayLike, qs: Sequence[ArrayLike],
                           dims: Sequence[int]) -> tuple[Vec, NDArray[np.int64]]:
    """Per-frame manipulability (F, C, d) of ``J W_M`` for M in ``dims``, and the rank (F, C) of each J_f."""
    from pipeline.control.feature_space import manipulability_per_dimension

    w = np.asarray(basis, dtype=float)
    per, ranks = [], []
    for q in qs:
        jac = task.function(robot, q).joint_jacobian
        per.append(manipulability_per_dimension(jac, w, dims))
        ranks.append([np.linalg.matrix_rank(jac @ w[:, :m]) for m in dims])
    return np.array(per), np.array(ranks, dtype=np.int64)


def _directions(labels: tuple[str, ...], patterns: tuple[str, ...]) -> NDArray[np.bool_]:
    if not patterns:
        return np.ones(len(labels), dtype=bool)
    mask = np.array([any(fnmatch.fnmatchcase(lab, p) for p in patterns) for lab in labels])
    if not mask.any():
        raise InputError(f"[select] directions {list(patterns)} match none of the task variables "
                         f"{list(labels)}; use glob patterns on these names, or [] for all", directions=patterns)
    return mask


def apply_rule(dims: NDArray[np.int64], mean: Vec, recon: Vec, min_rank: NDArray[np.int64], d: int,
               chosen: NDArray[np.bool_], labels: tuple[str, ...], cfg: ManipulabilitySelectorConfig,
               low: Vec, rule: str | None = None) -> tuple[int, str]:
    """The chosen M and the rule text of ``rule`` (default ``cfg.rule``; see
    :mod:`plugins.select_manipulability._rules`)."""
    rule = cfg.rule if rule is None else rule
    if rule == "plateau":
        return plateau_rule(dims, mean, recon, min_rank, d, chosen, labels, cfg.growth_tolerance, cfg.recon_tolerance)
    if rule == "threshold":
        return threshold_rule(dims, mean, recon, min_rank, d, chosen, labels, cfg.manipulability_fraction,
                              cfg.recon_tolerance, low)
    return fixed_rule(dims, mean, recon, min_rank, d, cfg.fixed_dims)


def plot_manipulability(space: FeatureSpace, low: Vec, path: Path, chosen: int | None = None) -> Path:
    """Fig. 5.5's analogue: reachable velocity per task variable vs M (features in principal order), the mean over
    the sampled frames solid and the minimum over them dotted, the rule's M (``chosen``, default ``space.dims``) a
    black line, the dissertation's M a grey dashed one; a last panel gives the reconstruction error (Fig. 5.2's
    quantity, as RMS [rad]). The title gives the space's M, completion included."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from pipeline.plots import legend, save_figure

    dims, labels = space.candidate_dims, space.task_labels
    chosen = space.dims if chosen is None else chosen
    groups = [("CoM rows [m/s]", [i for i, lab in enumerate(labels) if lab.startswith("com")]),
              ("other rows [rad/s]", [i for i, lab in enumerate(labels) if not lab.startswith("com")])]
    groups = [g for g in groups if g[1]]
    theirs = DISSERTATION_DIMS.get(space.task)
    fig, axes = plt.subplots(len(groups) + 1, 1, figsize=(8, 3 + 2.7 * len(groups)), sharex=True)
    for ax, (title, rows) in zip(axes, groups, strict=False):
        for i in rows:
            line, = ax.plot(dims, space.manipulability[:, i], marker=".", label=labels[i])
            ax.plot(dims, low[:, i], ls=":", color=line.get_color())
        ax.set_ylabel(title)
        style = [Line2D([], [], color="grey", label="solid: mean over the sampled frames"),
                 Line2D([], [], color="grey", ls=":", label="dotted: minimum over the frames"),
                 Line2D([], [], color="k", lw=0.8, label=f"rule's M = {chosen}")]
        if theirs:
            style.append(Line2D([], [], color="grey", ls="--", lw=0.8, label=f"dissertation M = {theirs}"))
        legend(ax, handles=[*ax.get_legend_handles_labels()[0], *style], fontsize=6, ncol=2)
    axes[-1].semilogy(dims, np.maximum(space.recon_error, 1e-6), marker=".")
    axes[-1].set_ylabel("reconstruction error [rad]")
    axes[-1].set_xlabel("number of features M (first M principal directions)")
    for ax in axes:
        ax.axvline(chosen, color="k", lw=0.8)
        if theirs:
            ax.axvline(theirs, color="grey", ls="--", lw=0.8)
        ax.grid(True, alpha=0.3)
    rule = space.rule.split(":", 1)[0]
    added = f" + {space.dims - chosen} task directions" if space.dims > chosen else ""
    fig.suptitle(f"manipulability of J·W_M ({space.method}, task {space.task}): M = {chosen}{added}\n{rule}",
                 fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


@hookimpl
def synergy_selectors() -> list[type[Selector]]:
    return [ManipulabilitySelector]
