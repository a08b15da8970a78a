"""``time_scale = 0``: find a time scale at which the retargeted output passes the feasibility checks.

The time scale a report gives (``time_scale_needed``) is exact for *that* output played slower, but retargeting
again at it gives another output: with more time per frame the IK follows the human more closely, and its joint
accelerations, hence torques, change (on a breakdance stretch the need went from 12.9 to 30.3, then 18.4). So the
search retargets at 1, then at the reported need rounded up to 0.1, until the output passes (at most ``rounds``
runs) or no retiming helps (``inf``). The report's ``time_scale_search`` lists every try.

A need beyond the option's largest time scale (:data:`MAX_TIME_SCALE`, ``max_scale``) does not end the search: the next
try is at ``max_scale`` itself, since a need is that of one output and a slower retarget may need far less (HOAP-2's
breakdance with ``trunk_limit_iterations = 4``: the try at 1 needs 101.4, from a torque relief re-solve's one-frame 4.2
rad jump, where retargets at 29.0, 30.1 and 33.7 pass). Only where ``max_scale`` fails too (or needs ``inf``) is the
output refused: the last try, ``feasible`` False, a note naming the need and the largest scale. Where it passes, its own
need says little (at 100 the breakdance's output needs 98.0: the velocity bound's margin, the output kept behind the
human at that speed), and the failing try's need was off the line too, so the search goes down inside the bracket ``[lo,
max_scale]`` (``lo`` the failing try) with up to :data:`DESCENT` more tries: at the bracket's midpoint, and after a
failing try at its own need rounded up (the rule the search began with, where that is inside the bracket), ending where
such a try passes; then ``refine`` and the bisection below go on from the lowest pass. The tries stay few, as each is a
full retarget of the clip: the try at ``max_scale`` takes the place of the stop (``rounds`` bounds it with the first
tries), the descent adds at most :data:`DESCENT`, where bisecting ``[1, 100]`` alone would take about ten to come within
0.1 of a need near 30, and the bisection's budget is as before; a clip whose needs stay within ``max_scale`` makes the
same tries as before (no descent).

The output that passes often needs far less than the scale it was made at (G1's jump twist: found at 63.0, needing
39.5 there), since the first try's need is that of an output the velocity bound kept behind the human. With
``refine`` > 0 the search goes on down from a passing output: up to ``refine`` more tries at its own need rounded
up, each kept if it passes, until one fails or needs no less (those tries follow in ``time_scale_search``).

Then, with ``bisect`` > 0, the search narrows the bracket between the largest failing scale tried below the lowest
passing one (``lo``) and that passing scale (``hi``) towards :data:`TOLERANCE`: up to ``bisect`` more tries, each on the
0.1 grid strictly inside the bracket, at the false-position estimate of where the output's need meets its scale (``need
− scale`` is > 0 at ``lo`` and ≤ 0 at ``hi``), or at the midpoint where ``lo`` is the try at 1 (whose need is off the
line the slower retargets' needs lie on, see above: HOAP-2's jump twist needs 12.9 at 1 but 7.0 at 6.9 and 12.6 at 12.9)
or a try whose need is beyond ``max_scale`` (a one-frame jump's, off the line too: the breakdance above needs 108.9 at
28.0, where 29.0 passes), where the last try did not halve the bracket or where a need is not a finite number, so the
bracket about halves at least every second try. A passing try becomes ``hi`` (its output kept), a failing one ``lo``.
What it guarantees: the output returned is the lowest-scale passing one among all tries, and ``time_scale_bracket``
gives ``[lo, hi]`` with ``lo`` a scale that failed (``None`` where ``hi`` is 1 or no try below it failed); ``hi − lo`` ≤
0.1 only where the tries sufficed. Feasibility need not be monotonic in the scale (each scale is a new retarget), so a
scale below ``lo`` may pass too; the search does not claim otherwise, and ``time_scale_search`` lists every try in
order.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline.artifacts import RobotTrajectory
from plugins.riley.dropouts import ranges

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

ROUNDS = 4
"""Tries of the search's main loop (at 1, at each need, at the largest scale); ``refine``, the bisection and the
descent from a pass at the largest scale add theirs (the report lists every try)."""
MAX_TIME_SCALE = 100.0
"""The largest ``time_scale`` riley accepts (:class:`plugins.riley.RileyConfig`): a need beyond it is tried at it."""
DESCENT = 3
"""At most this many tries down from a pass at the largest time scale reached from a need beyond it."""
TOLERANCE = 0.1
"""The bracket width at which the bisection stops (the grid the tries are on)."""


def round_up(scale: float) -> float:
    """``scale`` rounded up to 0.1 (at least 1)."""
    return max(1.0, math.ceil(scale * 10 - 1e-9) / 10)


def retarget_feasible(retarget_at: Callable[[float], RobotTrajectory], rounds: int = ROUNDS,
                      max_scale: float = MAX_TIME_SCALE, refine: int = 0, bisect: int = 0) -> RobotTrajectory:
    """The first output of ``retarget_at(time_scale)`` that passes (``report["feasible"]`` not False), trying 1 and
    then each run's rounded-up ``time_scale_needed`` (``max_scale`` where that is beyond it, then down from a pass
    there, :func:`_descend`), then with ``refine`` the lowest passing one of up to ``refine`` tries down from it,
    then with ``bisect`` the lowest passing one of up to ``bisect`` tries inside the failing/passing bracket (module
    docstring); else the last try, with a note saying why. Adds ``time_scale_search`` (and, where one passed,
    ``time_scale_bracket``) to its report."""
    tries: list[dict[str, object]] = []
    scale = 1.0
    beyond: tuple[float, float] | None = None  # the try (scale, need) whose need was beyond max_scale
    while True:
        traj = _tried(retarget_at, scale, tries)
        need = traj.report.get("time_scale_needed")
        if traj.report.get("feasible") is not False or not isinstance(need, float) or not math.isfinite(need) \
                or len(tries) >= rounds:
            break
        if round_up(need) <= max_scale:
            scale = round_up(need)
        elif scale < max_scale:
            beyond, scale = (scale, need), max_scale
        else:  # max_scale itself failed
            break
    if traj.report.get("feasible") is not False:
        if beyond is not None:
            traj, scale = _descend(retarget_at, traj, beyond[0], scale, tries)
        traj, scale = _refine(retarget_at, traj, scale, tries, refine)
        traj, bracket = _bisect(retarget_at, traj, scale, tries, bisect, max_scale)
        return dataclasses.replace(traj, report={**traj.report, "time_scale_search": tries,
                                                 "time_scale_bracket": bracket})
    notes = list(traj.report.get("notes", []))
    if not (isinstance(need, float) and math.isfinite(need)):
        why = "no time scale helps (a pose needs more than the torque limit even held still)"
    elif scale >= max_scale and round_up(need) > max_scale:
        why = f"the output retargeted at the largest time scale, {max_scale:g}, fails" if beyond is None else (
            f"the try at {beyond[0]:g} needs {beyond[1]:.1f}, beyond the largest time scale, {max_scale:g}, and the "
            f"output retargeted at {max_scale:g} fails too")
    else:  # the rounds ran out
        why = f"{len(tries)} tries" + (f" (the next would be at the largest time scale, {max_scale:g})"
                                      if round_up(need) > max_scale else "")
    notes.append(f"time_scale = 0 found no feasible time scale: {why}; the last try, at {scale:g}, needs {need}")
    return dataclasses.replace(traj, report={**traj.report, "notes": notes, "time_scale_search": tries})


def _tried(retarget_at: Callable[[float], RobotTrajectory], scale: float,
           tries: list[dict[str, object]]) -> RobotTrajectory:
    """``retarget_at(scale)``, its try (scale, need, verdict) appended to ``tries``."""
    traj = retarget_at(scale)
    tries.append({"time_scale": scale, "time_scale_needed": traj.report.get("time_scale_needed"),
                  "feasible": traj.report.get("feasible")})
    return traj


def _refine(retarget_at: Callable[[float], RobotTrajectory], passed: RobotTrajectory, scale: float,
            tries: list[dict[str, object]], refine: int) -> tuple[RobotTrajectory, float]:
    """The lowest passing output of up to ``refine`` tries down from ``passed`` (made at ``scale``), each at the last
    passing output's need rounded up, and the scale it was made at; the tries appended to ``tries``."""
    for _ in range(refine):
        need = passed.report.get("time_scale_needed")
        if not isinstance(need, float) or not round_up(need) < scale:
            break
        traj = _tried(retarget_at, round_up(need), tries)
        if traj.report.get("feasible") is False:
            break
        passed, scale = traj, round_up(need)
    return passed, scale


def _descend(retarget_at: Callable[[float], RobotTrajectory], passed: RobotTrajectory, lo: float, hi: float,
             tries: list[dict[str, object]], budget: int = DESCENT) -> tuple[RobotTrajectory, float]:
    """The lowest passing output of up to ``budget`` tries strictly inside ``(lo, hi)`` on the 0.1 grid (``passed``
    made at ``hi``, ``lo`` the failing try whose need was beyond it) and the scale it was made at: each try at the
    bracket's midpoint, or after a failing try at that try's rounded-up need where inside the bracket; a passing try
    becomes ``hi``, a failing one ``lo``; it ends where a try at a need passes (module docstring)."""
    follow: float | None = None  # the last failing try's rounded-up need
    for _ in range(budget):
        inside = [round(lo + TOLERANCE * k, 1) for k in range(1, round((hi - lo) / TOLERANCE))]
        if not inside:
            break
        scale = follow if follow in inside else min(inside, key=lambda s: (abs(s - round_up((lo + hi) / 2)), s))
        traj = _tried(retarget_at, scale, tries)
        need = traj.report.get("time_scale_needed")
        if traj.report.get("feasible") is False:
            lo, follow = scale, round_up(need) if isinstance(need, float) and math.isfinite(need) else None
            continue
        hi, passed = scale, traj
        if scale == follow:
            break
        follow = None
    return passed, hi


def _bisect(retarget_at: Callable[[float], RobotTrajectory], passed: RobotTrajectory, hi: float,
            tries: list[dict[str, object]], budget: int,
            max_scale: float = MAX_TIME_SCALE) -> tuple[RobotTrajectory, list[float | None]]:
    """The lowest passing output after up to ``budget`` tries inside the bracket of ``tries`` below ``passed`` (made
    at ``hi``, the lowest passing scale tried), and the bracket ``[lo, hi]`` at the end (module docstring; a ``lo``
    whose need is beyond ``max_scale`` is off the line, as the try at 1 is)."""
    failed = [float(str(t["time_scale"])) for t in tries if t["feasible"] is False and float(str(t["time_scale"])) < hi]
    if not failed:
        return passed, [None, hi]
    lo = max(failed)
    f_lo, f_hi = _excess(tries, lo), _excess(tries, hi)
    halved = True  # whether the last try halved the bracket (else the next one bisects)
    for _ in range(budget):
        inside = [round(lo + TOLERANCE * k, 1) for k in range(1, round((hi - lo) / TOLERANCE))]
        if not inside:
            break
        guess = (lo + hi) / 2
        if halved and lo > 1.0 and f_lo is not None and f_hi is not None and f_lo > 0 >= f_hi \
                and round_up(lo + f_lo) <= max_scale:
            guess = lo + f_lo * (hi - lo) / (f_lo - f_hi)
        scale = min(inside, key=lambda s: (abs(s - round_up(guess)), s))
        traj = _tried(retarget_at, scale, tries)
        width = hi - lo
        if traj.report.get("feasible") is False:
            lo, f_lo = scale, _excess(tries, scale)
        else:
            hi, f_hi, passed = scale, _excess(tries, scale), traj
        halved = hi - lo <= width / 2 + 1e-9
    return passed, [lo, hi]


def _excess(tries: list[dict[str, object]], scale: float) -> float | None:
    """``time_scale_needed − time_scale`` of the last try at ``scale`` (None where its need is not a finite number)."""
    need = [t["time_scale_needed"] for t in tries if t["time_scale"] == scale][-1]
    return need - scale if isinstance(need, float) and math.isfinite(need) else None


def held_still_overload(robot: Robot, qs: np.ndarray, rate: float, effort_limit: Any) -> dict[str, Any]:
    """Why no time scale helps: the frames whose pose, held still on the soles that touch the ground, needs more
    than a joint's torque limit (:func:`pipeline.robot.feasibility.torques`' static torques), the worst joint and
    torque, the frames over per joint (``joints``), the support they are in (``support``: ``"single (left)"``,
    ``"single (right)"``, ``"double"``, ``"none"``, the soles within the contact height), the lowest height of the
    sole off the ground in single support (``free_sole_height_mm``: a few mm means the robot stands on one foot where
    the human was about to step down or had just lifted) and the horizontal distance of the centre of mass from
    the stance sole (``com_from_sole_m``, the lever arm the stance leg holds), and a note saying so."""
    import pinocchio as pin

    from pipeline.robot import feasibility

    _, still = feasibility.torques(robot, qs, rate)
    limit = np.broadcast_to(np.asarray(effort_limit, dtype=float), (robot.n,))
    over = np.abs(still) > limit
    frames = np.flatnonzero(over.any(axis=1))
    if not frames.size:
        return {}
    t, j = (int(i) for i in np.unravel_index(int(np.argmax(np.abs(still) / limit)), still.shape))
    joints = {robot.joint_names[k]: int(over[:, k].sum()) for k in np.argsort(-over.sum(axis=0)) if over[:, k].any()}
    data = robot.model.createData()
    soles = [robot.frame_id(robot.description.feet.left_sole_site),
             robot.frame_id(robot.description.feet.right_sole_site)]
    support: dict[str, int] = {}
    free_h, lever = [], []
    for k in frames.tolist():
        on = feasibility.soles_on_ground(robot, data, qs[k])
        kind = {(True, True): "double", (False, False): "none", (True, False): "single (left)",
                (False, True): "single (right)"}[(on[0], on[1])]
        support[kind] = support.get(kind, 0) + 1
        if on[0] != on[1]:
            stance, free = (soles[0], soles[1]) if on[0] else (soles[1], soles[0])
            com = np.asarray(pin.centerOfMass(robot.model, data, qs[k]))
            free_h.append(float(data.oMf[free].translation[2]))
            lever.append(float(np.linalg.norm(com[:2] - data.oMf[stance].translation[:2])))
    main = max(support, key=lambda key: support[key])
    detail = f"{support[main]} in {main} support" if main != "none" else f"{support[main]} with no sole on the ground"
    if lever:
        detail += (f", the centre of mass {min(lever):.2f}-{max(lever):.2f} m from the stance sole, the other sole "
                   f"{1000 * min(free_h):.0f} mm or more above the ground")
    joint_text = ", ".join(f"{name} {count}" for name, count in list(joints.items())[:4])
    return {"frames": int(frames.size), "ranges": ranges(frames, 10), "worst_frame": t, "joint": robot.joint_names[j],
            "torque_nm": float(abs(still[t, j])), "limit_nm": float(limit[j]), "joints": joints, "support": support,
            "free_sole_height_mm": round(1000 * min(free_h), 2) if free_h else None,
            "com_from_sole_m": [round(min(lever), 3), round(max(lever), 3)] if lever else None,
            "note": f"no time scale makes the output feasible: held still, {frames.size} frames (first "
                    f"{ranges(frames, 3)}) need more than a joint's torque limit (worst: frame {t}, "
                    f"{robot.joint_names[j]} {abs(still[t, j]):.1f} N·m over {limit[j]:.1f}; frames over per joint: "
                    f"{joint_text}; {detail}; the soles on the ground are the robot's only support)"}
