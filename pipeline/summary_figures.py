"""The figures a person looks for first in a stage's result, with units in the key names.

:func:`figures` is the one source of what a run summary shows: the CLI prints them as a line per stage
(:func:`figures_line`) and puts them in every stage's ``--json`` entry as ``"figures"``, so a script never has to
parse ``meta.json`` for the retarget RMS, the chosen M, the ball momentum or whether the robot fell.
"""

from __future__ import annotations

import re
from typing import Any

ROLLOUT_KEYS = ("mode", "fell", "duration_s", "feet_on_ground_fraction", "penetration_max_mm", "zmp_inside_fraction",
                "min_support_margin_m", "com_lowering_pct", "feet_moved_mm", "demonstration_correlation",
                "ball_momentum_kg_m_s", "executed", "jumped")
"""The rollout's summary statistics shown, in this order, when the executor reports them."""

_COMPLETED = re.compile(r"; completion \(.*: M = (\d+) \+ (\d+) = (\d+)$")
"""The end of a FeatureSpace rule whose completion added task directions (select_manipulability's wording)."""


def _num(value: Any) -> Any:
    """A NumPy scalar as a plain Python number (JSON-ready); anything else unchanged."""
    item = getattr(value, "item", None)
    return item() if callable(item) and getattr(value, "shape", None) == () else value


def figures(artifact: Any) -> dict[str, Any]:
    """The summary figures of one artifact ({} for a kind without any), JSON-ready."""
    kind = getattr(artifact, "KIND", "")
    if kind == "motion":
        frames, points = int(artifact.markers.shape[0]), int(artifact.markers.shape[1])
        return {"points": points, "frames": frames, "rate_hz": float(artifact.rate),
                "duration_s": frames / float(artifact.rate) if artifact.rate else 0.0}
    if kind == "robot_trajectory" and "keypoint_rms_m" in artifact.report:
        r = artifact.report
        return {"keypoint_rms_m": _num(r["keypoint_rms_m"]), "worst_keypoint": r.get("worst_keypoint"),
                "joint_limit_violations": _num(r.get("joint_limit_violations")),
                "foot_skate_mean_mm": _num(r.get("foot_skate_mean_mm")),
                "penetration_max_mm": _num(r.get("penetration_max_mm")),
                "targets_missed": [k for k, v in r.get("targets", {}).items() if not v["met"]]}
    if kind == "robot_trajectory":
        return {"frames": int(artifact.joint_pos.shape[0]), "rate_hz": float(artifact.rate)}
    if kind == "rollout":
        st = artifact.summary_stats
        return {k: _num(st[k]) for k in ROLLOUT_KEYS if k in st}
    if kind == "policy":
        c = artifact.config
        out: dict[str, Any] = {"task": artifact.task, "algorithm": artifact.algorithm,
                               "episodes": len(artifact.learning_curve), "seed": artifact.seed}
        if "learned_momentum" in c and "baseline_momentum" in c:
            out["ball_momentum_kg_m_s"] = _num(c["learned_momentum"])
            out["baseline_momentum_kg_m_s"] = _num(c["baseline_momentum"])
        if c.get("kept_evaluation_at_episode") is not None:
            out["kept_evaluation_at_episode"] = c["kept_evaluation_at_episode"]
        return out
    if kind == "feature_space":
        added = task_directions_added(artifact.rule, int(artifact.dims))
        return {"chosen_dims": int(artifact.dims), "rule_dims": int(artifact.dims) - added,
                "task_directions_added": added, "joints": len(artifact.joint_names), "method": artifact.method,
                "task": artifact.task}
    if kind == "feature_basis":
        return {"method": artifact.method, "features": int(artifact.components.shape[1]),
                "recon_error_at_1_rad": float(artifact.recon_error[0])}
    return {}


def task_directions_added(rule: str, dims: int) -> int:
    """How many of a feature space's ``dims`` columns its completion added (the rule text ends "M = 21 + 2 = 23");
    0 without a completion clause, or when its numbers do not add up to ``dims``."""
    match = _COMPLETED.search(rule)
    if match is None:
        return 0
    m, k, total = (int(g) for g in match.groups())
    return k if m + k == total == dims else 0


def figures_line(kind: str, figs: dict[str, Any]) -> str:
    """The figures as the one line the run summary prints under a stage ("" when there are none to print)."""
    if kind == "robot_trajectory" and "keypoint_rms_m" in figs:
        missed = figs["targets_missed"]
        return (f"keypoint RMS {figs['keypoint_rms_m'] * 100:.2f} cm (worst {figs['worst_keypoint']}), "
                f"limit violations {figs['joint_limit_violations']}, skate {figs['foot_skate_mean_mm']:.2f} mm/frame, "
                f"penetration {figs['penetration_max_mm']:.2f} mm"
                + (f"; targets missed: {', '.join(missed)}" if missed else "; all targets met"))
    if kind == "rollout":
        return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in figs.items())
    if kind == "policy":
        line = f"{figs['task']} by {figs['algorithm']}: {figs['episodes']} episodes, seed {figs['seed']}"
        learned, baseline = figs.get("ball_momentum_kg_m_s"), figs.get("baseline_momentum_kg_m_s")
        if learned is not None and baseline:
            line += (f"; ball momentum {learned:.4f} kg·m/s vs {baseline:.4f} with the CoM held still "
                     f"(×{learned / baseline:.2f})")
        if figs.get("kept_evaluation_at_episode") is not None:
            line += f"; the mean policy evaluated after episode {figs['kept_evaluation_at_episode']} (the best)"
        return line
    if kind == "feature_space":
        added = figs.get("task_directions_added", 0)
        dims = figs["chosen_dims"]
        if added:
            dims = f"{figs['rule_dims']} + {added} task direction{'s' if added > 1 else ''} = {dims}"
        return f"chosen M = {dims} of {figs['joints']} ({figs['method']}, task {figs['task']})"
    if kind == "feature_basis":
        return (f"{figs['method']}: {figs['features']} features, recon error at M=1: "
                f"{figs['recon_error_at_1_rad']:.4f} rad")
    return ""
