"""The footstep walk's ``"auto"`` options, decided from the robot and the plan before anything is played.

A plan is *feasible* when its multibody ZMP (:mod:`pipeline.planning.plan_zmp`: the planned frames' CoM and
centroidal angular momentum) is inside the stance sole in at least ``FEASIBLE`` of its single-support frames.

* ``upper_body = "auto"``: the plan with the demonstration's waist and arms (``"demo"``) is made first; when it is
  not feasible, their motion about the stand pose is scaled down by 0.75, 0.5, 0.25 in turn (the same factor over the
  whole walk, so nothing jerks: :func:`scale_upper_body`) and the first feasible plan kept; when none is, the waist
  and arms hold the stand pose (``"hold"``). Measured (lead-in 0.5 s, step_scale 0.5, share inside): HOAP-2 PiG /
  BVH walk 0.97 / 0.99 (the demonstration's kept); G1 BVH 0.54 / 0.67 / 0.78 / 0.92 (a quarter of the
  demonstration's motion kept; its heavier arms move fast, models/g1/README.md), G1 PiG 0.24 at 1 and below 0.3 at
  every factor (held).
* ``step_scale = "auto"``: the largest of ``STEP_SCALES`` whose plan (with the upper body chosen) is feasible; when
  none is, the one whose share is highest (the smallest, as the share grows as the steps shorten). HOAP-2's and
  G1's BVH walk keep 0.5 (G1: share 0.92 with a quarter of the demonstration's upper body); G1's PiG walk, whose
  25 cm wide, fast steps swing G1's heavy legs out and back, is not feasible at any (held: 0.49 at 0.5, 0.61 at
  0.4, 0.77 at 0.3) and gets 0.3.

* the toe-out (``toe_out = "auto"``, the executor's only setting): the search above is made with the
  demonstration's soles (their yaw about the walking direction kept); when it finds no feasible plan, the plan at
  the step scale it chose is made again with every sole turned along the walking direction
  (:func:`pipeline.planning.footstep_plan.turn_steps`; the upper body decided again) and kept when it is feasible.
  G1's PiG walk toes out 18-26° (the BVH walk 7-8°): its multibody ZMP swings about 10 cm fore and aft in single
  support, which the turned 6 cm wide sole does not hold across (and the swing ankle roll meets its limit); along the
  walk its plan at 0.3 is inside throughout (1.00; 0.77 with the toe-out). The step scale is not raised with it:
  along the walk the plan passes up to 0.45 (0.91; 0.87 at 0.5), and G1 walks there, but on a knife edge
  (``leg_stiffness`` 5 or 15, ``feedback_gain`` 1 fall; at 0.3 they walk). Walks that pass with their toe-out
  (HOAP-2's, G1's BVH walk) are unchanged.

Every candidate tried is in the stats (``auto_tried``: ``[upper_body_scale, step_scale, share]`` each; 1: the
demonstration's upper body, 0: held; ``auto_tried_toe_out_0`` those along the walk), with the share of the plan
kept (``plan_zmp_inside_fraction``) and its ``toe_out``, so a run summary shows what was chosen and why.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from pipeline.artifacts import RobotTrajectory
from pipeline.planning.footstep_plan import FootstepPlan, plan_footsteps
from pipeline.planning.plan_zmp import multibody_zmp, single_support_inside
from pipeline.robot.model import Robot

FEASIBLE = 0.9
"""A plan is feasible when its multibody ZMP is inside the stance sole in this share of its single-support frames."""
UPPER_BODY_SCALES = (1.0, 0.75, 0.5, 0.25)
"""``upper_body = "auto"`` tries the demonstration's waist and arm motion scaled by these, largest first (module
docstring); when none is feasible the upper body holds the stand pose."""
STEP_SCALES = (0.5, 0.45, 0.4, 0.35, 0.3)
"""``step_scale = "auto"`` tries these, largest first (0.5: the fixed default before; HOAP-2 walks it)."""


def zmp_inside(robot: Robot, plan: FootstepPlan) -> float:
    """The share of ``plan``'s single-support frames whose multibody ZMP is inside the stance sole (no margin)."""
    return single_support_inside(multibody_zmp(robot, plan.trajectory), plan.gait,
                                 robot.description.feet.sole_size, 0.0)


def scale_upper_body(robot: Robot, traj: RobotTrajectory, scale: float) -> RobotTrajectory:
    """``traj`` with its waist and arm angles (every joint outside the ``legs`` group) moved towards the stand pose's:
    ``stand + scale · (q − stand)`` (1: as they are; 0: the stand pose)."""
    stand = robot.split_q(robot.pose_q("stand"))[2]
    others = np.array([name not in robot.joint_group("legs") for name in robot.joint_names])
    joints = np.array(traj.joint_pos, dtype=float)
    joints[:, others] = stand[others] + scale * (joints[:, others] - stand[others])
    return dataclasses.replace(traj, joint_pos=joints)


def plan_walk(robot: Robot, traj: RobotTrajectory, kp: Any, *, step_scale: float | str = "auto",
              upper_body: str = "auto", toe_out: float | str = "auto", **options: Any) -> FootstepPlan:
    """The footstep plan of ``traj`` with ``"auto"`` options decided as the module docstring says (the other
    ``options`` go to :func:`pipeline.planning.footstep_plan.plan_footsteps` as they are); its stats add
    ``step_scale``, ``upper_body_scale`` (1: the demonstration's, 0: held), ``plan_zmp_inside_fraction``, ``toe_out``
    and, where something was decided, ``auto_tried`` (``[upper_body_scale, step_scale, share]`` of every plan made
    with the demonstration's toe-out; ``auto_tried_toe_out_0`` those made with the soles turned along the walk, at
    the step scale the first search chose)."""
    if toe_out != "auto":
        return _plan_walk(robot, traj, kp, step_scale, upper_body, float(toe_out), options)
    plan = _plan_walk(robot, traj, kp, step_scale, upper_body, 1.0, options)
    if plan.stats["plan_zmp_inside_fraction"] >= FEASIBLE:
        return plan
    straight = _plan_walk(robot, traj, kp, plan.stats["step_scale"], upper_body, 0.0, options)
    if straight.stats["plan_zmp_inside_fraction"] < FEASIBLE:
        return plan
    straight.stats["auto_tried_toe_out_0"] = straight.stats.pop("auto_tried", [])
    straight.stats["auto_tried"] = plan.stats.get("auto_tried", [])
    return straight


def _plan_walk(robot: Robot, traj: RobotTrajectory, kp: Any, step_scale: float | str, upper_body: str,
               toe_out: float, options: dict[str, Any]) -> FootstepPlan:
    """:func:`plan_walk` at one ``toe_out``."""
    options = {**options, "toe_out": toe_out}
    tried: dict[tuple[float, float], tuple[float, FootstepPlan]] = {}

    def attempt(body: float, scale: float) -> float:
        if (body, scale) not in tried:
            source = traj if body in (0.0, 1.0) else scale_upper_body(robot, traj, body)
            plan = plan_footsteps(robot, source, kp, step_scale=scale, upper_body="hold" if body == 0.0 else "demo",
                                  **options)
            tried[body, scale] = (zmp_inside(robot, plan), plan)
        return tried[body, scale][0]

    first = STEP_SCALES[0] if step_scale == "auto" else float(step_scale)
    body = {"demo": 1.0, "hold": 0.0}.get(upper_body, 0.0)
    if upper_body == "auto":
        body = next((b for b in UPPER_BODY_SCALES if attempt(b, first) >= FEASIBLE), 0.0)
    scale = first
    if step_scale == "auto":
        shares = []
        for candidate in STEP_SCALES:
            shares.append((attempt(body, candidate), candidate))
            if shares[-1][0] >= FEASIBLE:
                break
        scale = shares[-1][1] if shares[-1][0] >= FEASIBLE else max(shares)[1]
    share = attempt(body, scale)
    plan = tried[body, scale][1]
    plan.stats["step_scale"] = scale
    plan.stats["upper_body_scale"] = body
    plan.stats["plan_zmp_inside_fraction"] = share
    if upper_body == "auto" or step_scale == "auto":
        plan.stats["auto_tried"] = [[b, s, round(sh, 4)] for (b, s), (sh, _) in tried.items()]
    return plan
