"""The footstep walk's ``"auto"`` options, decided from the robot and the plan before anything is played.

A plan is *feasible* when its multibody ZMP (:mod:`pipeline.planning.plan_zmp`: the planned frames' CoM and
centroidal angular momentum) is inside the stance sole in at least ``FEASIBLE`` of its single-support frames.

* ``upper_body = "auto"``: the plan with the demonstration's waist and arms (``"demo"``) is made first; when it is
  not feasible, the waist and arms hold the stand pose instead (``"hold"``) for the whole walk. Measured (lead-in
  1 s, step_scale 0.5, share inside): HOAP-2 PiG / BVH walk 0.964 / 0.984 (demo kept), G1 0.23 / 0.55 (held; its
  heavier arms move fast, models/g1/README.md).
* ``step_scale = "auto"``: the largest of ``STEP_SCALES`` whose plan (with the upper body chosen) is feasible; when
  none is, the one whose share is highest (the smallest, as the share grows as the steps shorten). HOAP-2's and
  G1's BVH walk keep 0.5 (share 1.0 with the upper body held); G1's PiG walk, whose 25 cm wide, fast steps swing
  G1's heavy legs out and back, is not feasible at any (0.47 at 0.5, 0.60 at 0.4, 0.75 at 0.3) and gets 0.3.

Every candidate tried is in the stats (``auto_tried``: ``[upper_body, step_scale, share]`` each), with the share of
the plan kept (``plan_zmp_inside_fraction``), so a run summary shows what was chosen and why.
"""

from __future__ import annotations

from typing import Any

from pipeline.artifacts import RobotTrajectory
from pipeline.planning.footstep_plan import FootstepPlan, plan_footsteps
from pipeline.planning.plan_zmp import multibody_zmp, single_support_inside
from pipeline.robot.model import Robot

FEASIBLE = 0.9
"""A plan is feasible when its multibody ZMP is inside the stance sole in this share of its single-support frames."""
STEP_SCALES = (0.5, 0.45, 0.4, 0.35, 0.3)
"""``step_scale = "auto"`` tries these, largest first (0.5: the fixed default before; HOAP-2 walks it)."""


def zmp_inside(robot: Robot, plan: FootstepPlan) -> float:
    """The share of ``plan``'s single-support frames whose multibody ZMP is inside the stance sole (no margin)."""
    return single_support_inside(multibody_zmp(robot, plan.trajectory), plan.gait,
                                 robot.description.feet.sole_size, 0.0)


def plan_walk(robot: Robot, traj: RobotTrajectory, kp: Any, *, step_scale: float | str = "auto",
              upper_body: str = "auto", **options: Any) -> FootstepPlan:
    """The footstep plan of ``traj`` with ``"auto"`` options decided as the module docstring says (the other
    ``options`` go to :func:`pipeline.planning.footstep_plan.plan_footsteps` as they are); its stats add
    ``step_scale``, ``plan_zmp_inside_fraction`` and, where something was decided, ``auto_tried``."""
    tried: list[tuple[str, float, float, FootstepPlan]] = []

    def attempt(body: str, scale: float) -> tuple[float, FootstepPlan]:
        for b, s, share, plan in tried:
            if b == body and s == scale:
                return share, plan
        plan = plan_footsteps(robot, traj, kp, step_scale=scale, upper_body=body, **options)
        share = zmp_inside(robot, plan)
        tried.append((body, scale, share, plan))
        return share, plan

    first = STEP_SCALES[0] if step_scale == "auto" else float(step_scale)
    body = upper_body
    if upper_body == "auto":
        body = "demo" if attempt("demo", first)[0] >= FEASIBLE else "hold"
    scale = first
    if step_scale == "auto":
        shares = []
        for candidate in STEP_SCALES:
            shares.append((attempt(body, candidate)[0], candidate))
            if shares[-1][0] >= FEASIBLE:
                break
        scale = shares[-1][1] if shares[-1][0] >= FEASIBLE else max(shares)[1]
    share, plan = attempt(body, scale)
    plan.stats["step_scale"] = scale
    plan.stats["plan_zmp_inside_fraction"] = share
    if upper_body == "auto" or step_scale == "auto":
        plan.stats["auto_tried"] = [[b, s, round(sh, 4)] for b, s, sh, _ in tried]
    return plan
