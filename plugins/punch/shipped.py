"""The punch policy shipped with a robot: ``models/<robot>/punch_policy/``, a policy artifact folder (meta.json +
arrays.npz, as the learn stage writes it) learned by the 5-seed study of ``benchmarks/punch.py``, with
``provenance.json`` (the command, seed, episodes, library versions and the study's figures) and a README beside it.

The punch executor runs it instead of its input with ``[execute] shipped_policy = true`` (``synergy demo`` does, so
its report shows a trained punch while its short learning run still shows the learning stage working).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from pipeline.artifacts import Policy
from pipeline.errors import InputError

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

FOLDER = "punch_policy"
"""The shipped policy's folder inside a robot's description folder (beside its robot.toml)."""
PROVENANCE = "provenance.json"
"""The file in :data:`FOLDER` that says how the policy was learned."""
PROVENANCE_KEYS = ("command", "seed", "episodes", "versions", "baseline_momentum_kg_m_s", "learned_momentum_kg_m_s")
"""What provenance.json must hold (more keys are kept)."""


@dataclass(frozen=True)
class ShippedPolicy:
    """A shipped punch policy and how it was learned."""

    policy: Policy
    provenance: dict[str, Any]
    folder: Path

    def describe(self, momentum: float) -> str:
        """One line for a run summary: ``shipped policy learned by `<command>` (seed S, E episodes): ×R``, R the
        ball ``momentum`` measured now over the policy's own baseline (the CoM held still)."""
        p = self.provenance
        base = float(self.policy.config.get("baseline_momentum") or p["baseline_momentum_kg_m_s"])
        return (f"shipped policy learned by `{p['command']}` (seed {p['seed']}, {p['episodes']} episodes): "
                f"×{momentum / base:.2f}")


def shipped_folder(robot: Robot) -> Path:
    """Where ``robot``'s shipped punch policy lives (it may not exist)."""
    return robot.description.folder / FOLDER


def load_shipped(robot: Robot) -> ShippedPolicy:
    """``robot``'s shipped punch policy. A missing folder, a policy folder that does not load (edited, wrong kind,
    another robot's) or a provenance.json without :data:`PROVENANCE_KEYS` is one InputError naming the path."""
    from pipeline.store import load_artifact

    folder = shipped_folder(robot)
    off = "or set [execute] shipped_policy = false to run the learned input policy"
    if not (folder / "meta.json").is_file():
        raise InputError(f"[execute] punch: robot {robot.name!r} ships no punch policy ({folder} has no meta.json); "
                         f"{off}", path=str(folder))
    policy = cast(Policy, load_artifact(folder, Policy))  # the kind is checked by load_artifact
    if policy.task != "punch" or policy.robot != robot.name:
        raise InputError(f"[execute] punch: {folder} holds a {policy.task!r} policy for robot {policy.robot!r}, "
                         f"not a punch policy for {robot.name!r}; {off}", path=str(folder))
    path = folder / PROVENANCE
    try:
        provenance = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"[execute] punch: {path} is unreadable ({exc}); restore it from the repository, {off}",
                         path=str(path)) from None
    missing = [k for k in PROVENANCE_KEYS if not isinstance(provenance, dict) or k not in provenance]
    if missing:
        raise InputError(f"[execute] punch: {path} lacks {', '.join(missing)}; restore it from the repository, "
                         f"{off}", path=str(path), key=missing[0])
    return ShippedPolicy(policy, provenance, folder)
