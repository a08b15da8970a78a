"""``riley`` retargeter: human markers -> robot trajectory, after Riley, Ude, Wade & Atkeson (2003).

1. joint centres (keypoints) from the markers through a marker-set TOML (:mod:`.markerset`);
2. every segment scaled to the robot's length, the root with the leg ratio (:mod:`.scaling`);
3. stance detected from the foot markers; in stance the sole is locked flat on the ground (:mod:`.feet`), a
   touchdown led onto the locked pose over a few frames (:mod:`.touchdown`); a swing target on the floor is a
   weighted task (``hold_floor_targets``), a held sole that the step lets go is solved again (:mod:`.pins`);
4. per-frame IK on the robot (Pinocchio; :mod:`pipeline.robot.ik`): keypoint positions, sole and pelvis
   orientations, joint limits as hard bounds, joint-velocity bounds, warm start and a smoothness term; a pose too
   heavy to hold still solved again with its static torques held under the limit (:mod:`.torque`; in a
   ``time_scale = 0`` search, or with ``torque_relief = "on"``);
5. a quality report and a plot (:mod:`.quality`): keypoint RMS, floor height, per-joint share of frames at a
   position limit, feasibility (:mod:`pipeline.robot.feasibility`) and the time scale it needs; the speed
   (frames/s, wall-clock, so not in the artifact) goes to ``retarget_speed.json`` in the run's extras.

The robot side is data: robot.toml's [frames] map keypoint names to robot frames.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import Motion, RobotTrajectory
from pipeline.config import option_error
from pipeline.errors import DataError
from pipeline.option_checks import check_ranges
from pipeline.stages import MarkerSetDraft, Retargeter, StageContext
from pipeline.video_options import check_video_options
from plugins.riley.dropouts import fill_dropouts, ranges
from plugins.riley.feet import LOCKS as STANCE_LOCKS
from plugins.riley.feet import StanceConfig, detect_stance, heading_of, sole_targets, stance_floor
from plugins.riley.limb_reach import LimbReach
from plugins.riley.limits import human_and_world_angles
from plugins.riley.markerset import choose_markerset, compute_keypoints, load_markerset, markerset_files
from plugins.riley.pins import HeldSoles, PinRepair, SoleGuard
from plugins.riley.quality import TARGETS, plot_report, quality_report
from plugins.riley.reach import FEET, Kinematics, chains
from plugins.riley.retime import held_still_overload, retarget_feasible
from plugins.riley.scaling import human_lengths, robot_lengths, scale_keypoints
from plugins.riley.torque import TorqueRelief
from plugins.riley.touchdown import TouchdownBlend, release_weights
from plugins.riley.trunk import trunk_model
from plugins.riley.trunk_lean import TrunkLean, chest_targets
from plugins.riley.trunk_limit import TrunkLimit

if TYPE_CHECKING:  # the IK, feasibility and the model pull Pinocchio, MuJoCo and SciPy: imported by retarget()
    from pipeline.robot import feasibility
    from pipeline.robot.ik import FrameIK
    from pipeline.robot.model import Robot

RELIEF_MODES = ("search", "on", "off")
"""``RileyConfig.torque_relief``'s values."""
Render = Callable[[RobotTrajectory], RobotTrajectory]
"""A solve's plot-and-video step: takes the trajectory kept (its final report), returns it with the video entry."""

POINT_WEIGHTS = {"pelvis": 1.0, "left_hip": 0.3, "right_hip": 0.3, "left_knee": 1.0, "right_knee": 1.0,
                 "left_ankle": 2.0, "right_ankle": 2.0, "chest": 1.0, "head": 0.3, "left_shoulder": 0.5,
                 "right_shoulder": 0.5, "left_elbow": 1.0, "right_elbow": 1.0, "left_hand": 1.5, "right_hand": 1.5}


@dataclass(frozen=True)
class RileyConfig:
    marker_set: str = "auto"
    """Marker-set name (plugins/riley/markersets) or path; "auto" picks the first that fits."""
    foot_weight: float = 20.0
    """[1] Weight of the sole position and orientation tasks (the other weights are relative to 1)."""
    swing_foot_weight: float = 2.0
    """[1] Weight of the sole tasks while the foot is in the air: low, so that a swing foot the joint speed limit
    keeps behind does not drag the pelvis and the stance leg after it (the sole corners stay hard)."""
    flight_tilt: float = 45.0
    """[deg] In flight (neither sole on the ground) while the human's trunk (pelvis to chest) tilts more than this
    from the vertical, the soles' orientation tasks are let go (weight 0 instead of ``swing_foot_weight``): their
    target is a flat foot turned to the human's heading, which a foot under an upright body is but one in a flip is
    not; held flat, the feet keep the robot's body upright while the human's turns over (HOAP-2 jump twist at its
    time scale: all-frame RMS 4.01 -> 2.34 cm, reachable RMS 1.91 -> 1.56 cm with 3d6d9c8's reach report, the
    1.5 cm target missed (1.87 -> 1.44 with cc8d7f8's, whose support class took no direction into account; 2.29 ->
    1.94 with e6ca2b4's classes); G1's: time scale found 99.5 -> 34.9, reachable RMS 6.19 -> 4.51 cm with
    cc8d7f8's report, 4.548 cm at 34.9 with 3d6d9c8's, against its 4.55 cm target). Upright flights (a kick's hop)
    keep them: let go there too, the karate kick of frames 1100-1250 needs time scale 12.2 instead of 6.9.
    180: never."""
    pelvis_orientation_weight: float = 0.05
    """[1] Weight of the pelvis orientation task (relative to the keypoint positions' 1): a light pull only."""
    trunk_lean_share: float | Literal["auto"] = "auto"
    """[1] In a frame that starts with a joint of a grounded leg at a position limit, this share of the pelvis
    orientation task's weight goes to the robot's chest frame instead (:mod:`plugins.riley.trunk_lean`: the human's
    trunk lean then falls partly to the robot's waist; the report's ``trunk_lean`` counts the frames); 0: never (the
    pelvis carries the whole lean; no chest task is set up). "auto" (the default): robot.toml ``[retarget]
    trunk_lean_share``, else 0. HOAP-2 sets 0.5: with the bisecting search (52d5704) it takes the jump twist's
    reachable RMS at the time scale found from 1.57 to 1.32 cm (8.2 -> 9.1) and the unseen variants from 52/60 to
    59/60 targets met, the breakdance found at 33.0 (30.2); G1 leaves it at 0 (its jump twist is found at 47.6
    with 0.5, 34.9 without); figures in :mod:`plugins.riley.trunk_lean`, docs/results/time_scale_search_52d5704.md."""
    weights: dict[str, float] = field(default_factory=dict)
    """Overrides of the keypoint position weights, e.g. {head = 0.0}."""
    iterations: int = 2
    """[1] Gauss–Newton iterations per frame (each frame starts from the previous frame's solution)."""
    trunk_limit_iterations: int | Literal["auto"] = "auto"
    """[1] Gauss–Newton iterations in a frame whose warm start has a trunk joint (one moving the chest relative to the
    pelvis: HOAP-2's waist) at a position limit (:mod:`plugins.riley.trunk_limit`: the damped steps leave the trunk's
    lean behind its optimum, at the limit; the report's ``trunk_limit`` counts the frames); 0 (or at most
    ``iterations``): ``iterations`` there too. "auto" (the default): robot.toml ``[retarget] trunk_limit_iterations``,
    else 0; neither bundled robot sets it. On HOAP-2 6 (:data:`plugins.riley.trunk_limit.ITERATIONS`) takes its 2x
    squat's waist at the limit 11.0 -> 10.1 % of frames, artefact share 10.4 -> 9.4 %, unseen variants 59/60 -> 60/60,
    for 29 % more CPU on the karate clip at time scale 1, where the waist starts 32 % of the frames at a limit
    (issue #24's 3x lost), and its jump twist found at 9.3 (9.1); 4: +18 %, but the breakdance's try at 1 then needs
    101.4, past the search's 100 (the search then tries 100 and finds 33.7, 7eec8df). On G1 with 6 the jump twist
    is found at 49.8, reachable RMS 4.695 cm (34.9, 4.548 without; docs/results/squat2x_waist_limit_3455309.md)."""
    smoothness: float = 1e-3
    """[1] Weight of the pull towards the previous frame's configuration (smooth in time)."""
    damping: float = 1e-2
    """[1] Levenberg–Marquardt damping: keeps near-singular limbs (straight arms, knees) from jittering."""
    acceleration: float = 0.0
    """[1] Weight of the pull towards the constant-velocity prediction q[t−1] + (q[t−1] − q[t−2]) (per rad, like
    ``smoothness``): penalises joint and base acceleration, against the frame-to-frame velocity flips that make a
    clip need a large ``time_scale`` for torque. 0: off (the default: on HOAP-2 it raised the karate clip's time
    scale and cost RMS on several; since the touchdown lead and the released box step the default's time scales are
    lower than with it on the walks; figures by ``python -m benchmarks.retarget_acceleration``)."""
    acceleration_limit: float = 0.0
    """[rad/s²] Hard bound on each joint's acceleration, |q[t] − prediction| ≤ acceleration_limit · dt² (dt after
    ``time_scale``), braking ahead of position limits; 0: none. Scale it with the robot's velocity limit
    (e.g. 200 for HOAP-2's 5 rad/s, 800 for G1's 20)."""
    velocity_limit: float = 0.0
    """[rad/s] the robot's joint velocity limit; 0 takes it from robot.toml. The IK plans to
    :func:`pipeline.robot.feasibility.planning_velocity` of it (a margin below the limit)."""
    time_scale: float = 1.0
    """[1] Retime the demonstration: > 1 plays it that many times slower (the output rate is the clip's / time_scale).
    The report's ``time_scale_needed`` is the smallest value at which the output passes the feasibility checks.
    0 searches one: retargets at 1, then at each run's ``time_scale_needed`` until the output passes, then narrows
    the bracket below it (``bisect_time_scale``) and keeps the lowest passing output (:mod:`plugins.riley.retime`;
    the report's ``time_scale_search`` lists the tries)."""
    refine_time_scale: int = 0
    """[1] In a ``time_scale = 0`` search, up to this many more tries down from the first output that passes, each at
    the last passing output's own need (:mod:`plugins.riley.retime`); 0: the first that passes."""
    bisect_time_scale: int = 2
    """[1] In a ``time_scale = 0`` search, up to this many more tries inside the bracket between the largest failing
    scale tried and the lowest passing one (false position on the 0.1 grid, :mod:`plugins.riley.retime`), keeping
    the lowest passing output; the report's ``time_scale_bracket`` gives the bracket reached. 0: none. With 2 (at
    most twice the old search's retargets on karate) HOAP-2's scales found go 8.7 -> 8.0 (karate), 12.9 -> 8.2 (jump
    twist), 30.2 -> 30.2 (breakdance); with 4: 5.7, 7.2, 30.1 (docs/results/time_scale_search_52d5704.md)."""
    torque_relief: str = "search"
    """Solve a frame again with a static-torque task where its pose, held still, needs more than
    ``1 − TORQUE_MARGIN`` of a joint's torque limit (:mod:`plugins.riley.torque`; no time scale cures such a pose):
    "on", "off", or "search" (the default): on in a ``time_scale = 0`` search for a feasible output, off at a
    given time scale, so a retarget at a given time scale is the plain one (the body follows the human's trunk; on
    G1 the relief costs up to 2 cm of keypoint RMS). The report's ``torque_relief`` lists the frames when on."""
    torque_margin: float | Literal["auto"] = "auto"
    """[1] The share of each joint's torque limit the torque relief keeps free of static torque (the rest is left to
    the motion's dynamics, which retiming scales). "auto": robot.toml ``[retarget] torque_margin``, else
    :data:`pipeline.robot.feasibility.TORQUE_MARGIN` (0.1)."""
    twist_weight: float = 1e-2
    """[1] Pull of hip yaw/roll and ankle roll towards the stand pose (avoids twisted-leg solutions)."""
    limb_reach: float = 0.5
    """[1] Move an arm's elbow and hand targets this share of the way to the human's distance from the robot's
    shoulder (the previous frame's), keeping their direction from it (:mod:`plugins.riley.limb_reach`; 0: off): an
    arm whose shoulder the trunk cannot bring to the human's does not fold or stretch past the human's elbow angle
    to reach them. 0.5: the karate clip's left elbow at its limit in 10 % of frames (24 % with 0) for +0.04 cm of
    keypoint RMS (1: 8 %, +0.18 cm)."""
    lock_stance: bool = True
    """Hold soles in stance as equality constraints (no slide, no sink) rather than weighted tasks."""
    hold_floor_targets: bool = False
    """Also hold a sole as an equality where the human's foot is not in stance but its sole target lies on the floor
    (the scaled swing target clamped to z = 0: a foot sliding or pivoting on the floor, a breakdance's footwork). Off
    (the default since this option came in): such a target is a task of the stance weight (``foot_weight``), and the
    sole's floor corners keep it from sinking. Held, its pin slides with the human's foot, scaled to the robot's legs,
    and two such pins can move further apart than the legs reach: G1's breakdance at 93.4 had its soles 0.85-1.03 m
    apart (docs/results/held_soles_flip_8d9fc6f.md). Measured with the search at 6024162 (time scale found /
    reachable RMS cm, held -> not held): HOAP-2 breakdance 32.5 / 2.196 -> 25.6 / 2.145, PiG walk 3.2 / 1.065 -> 3.1
    / 1.062, basketball 3.0 / 0.661 -> 2.7 / 0.656, karate 7.4 / 1.426 -> 7.7 / 1.423, jump twist 9.1 / 1.316 ->
    10.2 / 1.304, squat and BVH walk the same; G1 breakdance 67.6 / 8.768 (skate 5.13 mm/frame) -> 51.8 / 8.02 (4.80),
    karate 71.6 / 4.322 -> 71.6 / 4.217, jump twist 34.9 / 4.548 -> 46.4 / 4.476, basketball 23.6 / 2.935 -> 22.2 /
    2.750, PiG walk 1.965 -> 1.957 and BVH walk 2.597 -> 2.608 at the same scales, squat the same."""
    touchdown_time: float = 0.1
    """[s] (of the clip) A sole that touches down is led from where the robot's sole is onto its locked stance pose
    over this long instead of in one frame (:mod:`plugins.riley.touchdown`); 0: at once. 0.07-0.1 s gave the same
    figures on the shared clips; on the jump-twist stretch of tests/plugins/test_riley_quality.py, where the robot
    is lost (RMS 9.5 cm at any setting), whether one pose is too heavy to hold still is chance (0.05-0.08: yes)."""
    liftoff_time: float | Literal["auto"] = "auto"
    """[s] (of the clip) After a lift-off the sole's weight falls from as good as held to ``swing_foot_weight`` over
    this long (:func:`plugins.riley.touchdown.release_weights`) instead of at once, so the body does not rise by the
    stretched legs' deficit in one frame, and a stance shorter than its touchdown lead hands its led offset on
    fading (:class:`plugins.riley.touchdown.TouchdownBlend` ``fade``); 0: at once. "auto": robot.toml
    ``[retarget] liftoff_time``, else 0 (no robot sets it: on G1 0.05 takes the walks' base accelerations from
    290-360 to 59-76 m/s², but the time scale found from 18.6 to 22.1 on the PiG walk; on HOAP-2 it raised the
    karate and jump-twist time scales; figures in models/g1/README.md)."""
    pin_tolerance: float | Literal["auto"] = "auto"
    """[m] A frame whose step left a held sole further than this from its pin is solved again with a step that
    keeps it (:mod:`plugins.riley.pins`; the report's ``pin_repair`` lists the frames); 0: never. "auto": robot.toml
    ``[retarget] pin_tolerance``, else 0 (no robot sets it: on G1 0.001 takes the breakdance's skate from 14.8 to
    1.4 mm/frame, but where no pose holds both soles, as in G1's wide karate stances, holding them costs keypoint
    RMS; figures in models/g1/README.md)."""
    active_set: str = "passes"
    """The IK step's box active set (:attr:`pipeline.robot.ik.IKConfig.active_set`): "passes", or "exact" (keeps the
    held soles every step, relaxing the velocity bound first; the report's ``active_set`` counts the frames)."""
    held_line_search: int = 0
    """[1] Halvings of an IK step whose pose holds the held soles worse than the pose it left (the least-violating
    step length taken where none holds them as well: :mod:`pipeline.robot.ik.held_search`; the report's
    ``active_set`` counts the frames); 0: off."""
    relief_held_search: int | Literal["auto"] = "auto"
    """[1] ``held_line_search`` for the torque relief's re-solves only (:class:`plugins.riley.torque.TorqueRelief`;
    the frame's own solve keeps ``held_line_search``): their large steps towards the static-torque rows are taken
    only as far as the pose holds the held soles as well as the pose they left; 0: off. "auto" (the default):
    robot.toml ``[retarget] relief_held_search``, else 0. G1 states 5 (with ``relief_held_tolerance = 0.2``: its karate
    found at 71.6 instead of 89.0, both targets met; :mod:`plugins.riley.torque`), HOAP-2 none."""
    relief_held_tolerance: float | Literal["auto"] = "auto"
    """[m] The held line search's tolerance in the torque relief's re-solves (``relief_held_search``): a re-solve's
    step may leave a held sole up to this far from its pin without being shrunk (never further than that or than the
    step's start). "auto" (the default): robot.toml ``[retarget] relief_held_tolerance``, else the IK's own,
    :data:`pipeline.robot.ik.held_search.TOLERANCE`."""
    stance_lock: str = "start"
    """Where a stance's sole is pinned (:mod:`plugins.riley.feet`): "start", where the stance began, or "median",
    the median over the stance of where the scaled ankle puts the sole (led onto it before touchdown). Measured with
    the time-scale search at 1d34e59 (time scale found / reachable RMS cm, start -> median): HOAP-2 karate 7.4 / 1.426
    -> 6.9 / 1.311, PiG walk 3.2 / 1.065 -> 3.1 / 1.007, basketball 3.0 / 0.661 -> 2.9 / 0.637, BVH walk 2.8 / 0.614
    -> 2.7 / 0.602, jump twist 9.1 / 1.316 -> 7.2 / 1.366, breakdance 33.0 / 2.192 -> 28.1 / 2.261, but the squat 1.0
    / 0.740 -> 1.2 / 0.662 (its static torque need at 1.0 rises 0.95 -> 1.16); on G1 karate 71.6 / 4.32 -> 56.2 /
    4.60 and jump twist 34.9 / 4.548 -> 40.9 / 4.634 miss their 4.55 target, and the breakdance is refused at 100.
    Hence opt-in (before the SoleGuard of daf9b03)."""
    stance_speed: float = 0.35
    """[m/s] A foot is in stance while its heel-toe centre moves slower than this horizontally ..."""
    stance_height: float = 0.06
    """[m] ... and its heel or toe is within this height above the floor estimated from the clip."""
    plot: bool = True
    """Write retarget_quality.png (the quality report's figures) beside the artifact."""
    video: bool = False
    """Render retarget.mp4 (the robot with the scaled keypoint targets as spheres, and the scaled human as a stick
    figure beside it) when offscreen GL is available."""
    video_width: int = 320
    """[px] retarget.mp4's width (even, 16 to 4096)."""
    video_height: int = 240
    """[px] retarget.mp4's height (even, 16 to 4096)."""
    video_fps: float = 30.0
    """[Hz] retarget.mp4's highest frame rate (the clip's frames are strided down to it; it plays in real time)."""

    def __post_init__(self) -> None:
        check_video_options("retarget", self.video_width, self.video_height, self.video_fps)
        check_ranges(self, at_least_one=("iterations",), positive=("stance_speed", "stance_height"),
                     nonnegative=("foot_weight", "swing_foot_weight", "pelvis_orientation_weight", "smoothness",
                                  "damping", "velocity_limit", "twist_weight", "acceleration", "held_line_search",
                                  "acceleration_limit", "touchdown_time", "limb_reach", "flight_tilt"))
        if self.trunk_lean_share != "auto" and not (isinstance(self.trunk_lean_share, float | int)
                                                    and 0 <= self.trunk_lean_share <= 1):
            raise option_error("trunk_lean_share", self.trunk_lean_share, 'must be between 0 and 1 or "auto"')
        if self.refine_time_scale < 0:
            raise option_error("refine_time_scale", self.refine_time_scale, "must be >= 0 (0: no refinement)")
        if self.bisect_time_scale < 0:
            raise option_error("bisect_time_scale", self.bisect_time_scale, "must be >= 0 (0: no bisection)")
        if self.torque_margin != "auto" and not (isinstance(self.torque_margin, float | int)
                                                 and 0 < self.torque_margin < 1):
            raise option_error("torque_margin", self.torque_margin, 'must be in (0, 1) or "auto"')
        if self.trunk_limit_iterations != "auto" and not (isinstance(self.trunk_limit_iterations, int)
                                                          and not isinstance(self.trunk_limit_iterations, bool)
                                                          and self.trunk_limit_iterations >= 0):
            raise option_error("trunk_limit_iterations", self.trunk_limit_iterations,
                               'must be a whole number >= 0 (0: off) or "auto" (robot.toml\'s [retarget])')
        if self.relief_held_search != "auto" and not (isinstance(self.relief_held_search, int)
                                                      and not isinstance(self.relief_held_search, bool)
                                                      and self.relief_held_search >= 0):
            raise option_error("relief_held_search", self.relief_held_search,
                               'must be a whole number >= 0 (0: off) or "auto" (robot.toml\'s [retarget])')
        for key in ("liftoff_time", "pin_tolerance", "relief_held_tolerance"):
            value = getattr(self, key)
            if value != "auto" and not (isinstance(value, float | int) and 0 <= value < math.inf):
                off = "" if key == "relief_held_tolerance" else " (0: off)"
                raise option_error(key, value, f'must be a number >= 0{off} or "auto" (robot.toml\'s [retarget])')
        if not (math.isfinite(self.time_scale) and (0.1 <= self.time_scale <= 100.0 or self.time_scale == 0)):
            raise option_error("time_scale", self.time_scale, "must be between 0.1 and 100 (1 plays the clip at its "
                               "own speed, 2 twice as slow), or 0 to search a feasible one")
        if self.stance_lock not in STANCE_LOCKS:
            raise option_error("stance_lock", self.stance_lock, f"must be one of {', '.join(STANCE_LOCKS)}")
        if self.active_set not in ("passes", "exact"):
            raise option_error("active_set", self.active_set, "must be one of passes, exact")
        if self.torque_relief not in RELIEF_MODES:
            raise option_error("torque_relief", self.torque_relief, f"must be one of {', '.join(RELIEF_MODES)}")
        if self.marker_set != "auto":
            load_markerset(self.marker_set)  # an unknown marker set is a config error, before anything runs


class RileyRetargeter(Retargeter):
    """Riley-style retargeting: scale limbs to the robot, then per-frame IK with feet locked in stance."""

    name = "riley"
    version = "0.1.0"
    Config = RileyConfig
    config: RileyConfig

    @classmethod
    def reads(cls, options: RileyConfig, robot: str) -> tuple[Path, ...]:
        """The marker-set files the ``marker_set`` option reads (:func:`plugins.riley.markerset.markerset_files`): an
        edited set reruns the retarget on ``--resume`` and in a batch."""
        return markerset_files(options.marker_set)

    @classmethod
    def draft_markerset(cls, motion: Motion) -> MarkerSetDraft:
        """A first marker set for ``motion``'s labels from the closest shipped set (:mod:`plugins.riley.draft`)."""
        from plugins.riley.draft import draft

        result = draft(motion)
        return MarkerSetDraft(text=result.text, template=result.template, todo=tuple(result.todo))

    def retarget(self, motion: Motion, ctx: StageContext) -> RobotTrajectory:
        cfg = self.config
        if cfg.time_scale != 0:
            traj, render = self._solve(motion, ctx)
            return render(traj)
        renders: dict[float, Render] = {}  # search a feasible time scale: retarget at 1, then at each run's need

        def at(scale: float) -> RobotTrajectory:
            relief = "on" if cfg.torque_relief == "search" else cfg.torque_relief
            config = dataclasses.replace(cfg, time_scale=scale, torque_relief=relief)
            traj, render = type(self)(config)._solve(motion, ctx)
            renders[scale] = render
            return traj

        found = retarget_feasible(at, refine=cfg.refine_time_scale, bisect=cfg.bisect_time_scale)
        return renders[float(found.report["time_scale"])](found)  # the plot and the video once, of the chosen try

    def _solve(self, motion: Motion, ctx: StageContext) -> tuple[RobotTrajectory, Render]:
        """The retargeted trajectory at ``config.time_scale`` and the step that renders its plot and video (run
        once, for the output kept: a ``time_scale = 0`` search solves several times)."""
        from pipeline.robot import feasibility
        from pipeline.robot.ik import FrameIK, FrameIKConfig, FrameTargets, held_search

        cfg = self.config
        start = time.perf_counter()
        robot = ctx.robot
        file = motion.source.get("file", "motion")
        if not motion.labels and motion.joint_pos is not None:
            raise DataError(f"{file}: a joint-space motion ({len(motion.joint_names)} joints, no markers); retarget it "
                            "with [retarget] plugin = \"joints\" (joint names matched to the robot's)",
                            path=str(file))
        ms = choose_markerset(motion, cfg.marker_set)
        motion, dropouts = fill_dropouts(motion, ms)
        human, ok = compute_keypoints(motion, ms)
        invalid = {k: {"frames": int((~v).sum()), "ranges": ranges(np.flatnonzero(~v))} for k, v in ok.items()
                   if not v.all()}
        human = {k: _fill_invalid(v, ok[k]) for k, v in human.items()}
        skip = _leading_outliers(human)
        if skip:  # e.g. a BVH's T-pose reference frame before the take: dropped and reported
            human = {k: v[skip:] for k, v in human.items()}
            ok = {k: v[skip:] for k, v in ok.items()}
            motion = dataclasses.replace(motion, markers=motion.markers[skip:], valid=motion.valid[skip:],
                                         first_frame=motion.first_frame + skip)
        q_stand = robot.pose_q("stand")
        h_len, r_len = human_lengths(human, ok), robot_lengths(robot, q_stand)
        targets, ratios, root_ratio = scale_keypoints(human, h_len, r_len)

        stance_cfg = StanceConfig(speed=cfg.stance_speed, height=cfg.stance_height)
        floor = stance_floor([human["left_heel"], human["right_heel"]], [human["left_toe"], human["right_toe"]],
                             motion.rate, stance_cfg)
        stance = np.array([detect_stance(human[f"{s}_heel"], human[f"{s}_toe"], motion.rate, floor, stance_cfg)
                           for s in ("left", "right")])
        # vertical alignment: in stance the scaled ankles sit at the robot's ankle height above its sole
        ankle_h = {s: float(robot.frame_placement(robot.keypoint_frame(f"{s}_ankle"), q_stand)[0][2]
                            - robot.frame_placement(robot.keypoint_frame(f"{s}_foot"), q_stand)[0][2])
                   for s in ("left", "right")}
        ankle_z = np.concatenate([targets[f"{s}_ankle"][stance[i], 2] for i, s in enumerate(("left", "right"))])
        if ankle_z.size == 0:
            ankle_z = np.concatenate([targets[f"{s}_ankle"][:, 2] for s in ("left", "right")])
        shift = np.mean(list(ankle_h.values())) - float(np.median(ankle_z))
        for k in targets:
            targets[k] = targets[k] + np.array([0.0, 0.0, shift])

        soles = []
        for i, side in enumerate(("left", "right")):
            p_a, _ = robot.frame_placement(robot.keypoint_frame(f"{side}_ankle"), q_stand)
            p_s, r_s = robot.frame_placement(robot.keypoint_frame(f"{side}_foot"), q_stand)
            offset = r_s.T @ (p_s - p_a)
            soles.append(sole_targets(targets[f"{side}_ankle"], heading_of(human[f"{side}_heel"],
                                      human[f"{side}_toe"]), stance[i], offset, stance_cfg.blend,
                                      cfg.stance_lock))

        point_kps = [k for k in POINT_WEIGHTS if k in targets]
        weights = np.array([cfg.weights.get(k, POINT_WEIGHTS[k]) for k in point_kps])
        frames = [robot.keypoint_frame(k) for k in point_kps]
        sole_frames = [robot.keypoint_frame("left_foot"), robot.keypoint_frame("right_foot")]
        pelvis_frame = robot.keypoint_frame("pelvis")
        lean_share = robot_option(robot, "trunk_lean_share", cfg.trunk_lean_share)
        if lean_share > 1:
            raise DataError(f"{robot.description.folder / 'robot.toml'}: [retarget] trunk_lean_share = {lean_share!r} "
                            "must be between 0 and 1 (0: off)")
        lean_frames = [robot.keypoint_frame("chest")] if lean_share > 0 and "chest" in targets else []
        v_limit = cfg.velocity_limit or robot.description.velocity_limit
        vmax = feasibility.planning_velocity(v_limit)
        ik = FrameIK(robot, frames + sole_frames, [*sole_frames, pelvis_frame, *lean_frames], q_stand,
                     FrameIKConfig(iterations=cfg.iterations, smoothness=cfg.smoothness, damping=cfg.damping,
                                   velocity_limit=vmax, acceleration=cfg.acceleration,
                                   acceleration_limit=cfg.acceleration_limit, active_set=cfg.active_set,
                                   held_line_search=cfg.held_line_search))
        ik.set_posture_weights({j: cfg.twist_weight for j in _posture_joints(robot)})
        hx, hy = robot.description.feet.sole_size[0] / 2, robot.description.feet.sole_size[1] / 2
        corners = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
        ik.set_floor_corners([(len(point_kps), corners), (len(point_kps) + 1, corners)])  # soles never sink
        relief = TorqueRelief(ik, robot.effort_limits, margin=robot_option(robot, "torque_margin", cfg.torque_margin,
                                                                          feasibility.TORQUE_MARGIN),
                              held_line_search=_whole(robot, "relief_held_search", cfg.relief_held_search),
                              held_tolerance=robot_option(robot, "relief_held_tolerance", cfg.relief_held_tolerance,
                                                          held_search.TOLERANCE)) \
            if cfg.torque_relief == "on" else None
        pin_tolerance = robot_option(robot, "pin_tolerance", cfg.pin_tolerance) if cfg.lock_stance else 0.0
        pins = PinRepair(ik, len(point_kps), pin_tolerance) if pin_tolerance > 0 else None
        held = HeldSoles(ik, motion.markers.shape[0], cfg.active_set)
        pelvis_rot = _pelvis_rotation(human)
        n = motion.markers.shape[0]
        all_w = np.r_[weights, cfg.foot_weight, cfg.foot_weight]
        rot_w = np.array([cfg.foot_weight, cfg.foot_weight, cfg.pelvis_orientation_weight] + [0.0] * len(lean_frames))
        q = q_stand.copy()
        q[:2] = targets["pelvis"][0, :2]
        qs = np.empty((n, robot.nq))
        rate = motion.rate / cfg.time_scale
        dt = 1.0 / rate
        tgt = np.stack([targets[k] for k in point_kps], axis=1)
        grounded = stance.T | (np.stack([soles[0][0][:, 2], soles[1][0][:, 2]], axis=1) <= 1e-3)  # (T, 2)
        pinned = grounded if cfg.hold_floor_targets else stance.T  # the soles held as equalities (hold_floor_targets)
        hard_points = np.concatenate([np.zeros((n, len(point_kps)), bool), pinned], axis=1)
        hard_rots = np.concatenate([pinned, np.zeros((n, 1 + len(lean_frames)), bool)], axis=1)
        ok_matrix = np.concatenate([np.stack([ok[k] for k in point_kps], axis=1), np.ones((n, 2), bool)],
                                   axis=1).astype(float)
        # every frame's targets and weights at once; the loop only indexes them
        points_all = np.concatenate([tgt, soles[0][0][:, None], soles[1][0][:, None]], axis=1)  # (n, P + 2, 3)
        rots_all = np.stack([soles[0][1], soles[1][1], pelvis_rot,
                             *[chest_targets(robot, pelvis_frame, f, q_stand, pelvis_rot) for f in lean_frames]],
                            axis=1)  # (n, 3 or 4, 3, 3)
        lean = TrunkLean(robot, chains(robot, point_kps)["pelvis"].support, grounded, lean_share, 2) \
            if lean_frames else None
        w_all = all_w * ok_matrix
        liftoff = robot_option(robot, "liftoff_time", cfg.liftoff_time) if cfg.lock_stance else 0.0
        w_all[:, -2:] = release_weights(grounded, cfg.foot_weight, cfg.swing_foot_weight, round(liftoff * motion.rate))
        rot_w_all = np.repeat(rot_w[None], n, axis=0)
        rot_w_all[:, :2] = w_all[:, -2:]
        rot_w_all[~grounded.any(axis=1) & (_tilt_deg(targets) > cfg.flight_tilt), :2] = 0.0  # see flight_tilt
        guard = SoleGuard(ik, len(point_kps), pinned) if cfg.lock_stance else None  # the soles held hard
        touchdown = TouchdownBlend(grounded, round(cfg.touchdown_time * motion.rate) if cfg.lock_stance else 0,
                                   fade=liftoff > 0)
        n_kp = len(point_kps)

        def soles_now() -> tuple[np.ndarray, np.ndarray]:
            pos, rot = ik.placements(q)
            return pos[n_kp:], rot[:2]

        trunk_chain = chains(robot, point_kps).get("chest")
        trunk_iterations = robot_option(robot, "trunk_limit_iterations", cfg.trunk_limit_iterations)
        if trunk_iterations != int(trunk_iterations):
            raise DataError(f"{robot.description.folder / 'robot.toml'}: [retarget] trunk_limit_iterations = "
                            f"{trunk_iterations:g} must be a whole number >= 0 (0: off)")
        trunk_limit = TrunkLimit(robot, trunk_chain.joints, int(trunk_iterations)) \
            if trunk_iterations > cfg.iterations and trunk_chain is not None else None
        limbs = LimbReach(point_kps, chains(robot, point_kps), tgt, cfg.limb_reach) if cfg.limb_reach else None
        for t in ctx.progress(range(n), total=n, desc="retarget"):
            first = t == 0
            points_t, rots_t = points_all[t], rots_all[t]
            if limbs is not None and not first:
                points_t = limbs.adjust(t, points_t, (ik if guard is None else guard).placements(q)[0][:n_kp])
            locked = (points_t[n_kp:], rots_t[:2])
            led = touchdown.lead(t, locked, soles_now)
            if led is not locked:
                points_t, rots_t = np.concatenate([points_t[:n_kp], led[0]]), np.concatenate([led[1], rots_t[2:]])
            frame = FrameTargets(points_t, w_all[t], rots_t,
                                 rot_w_all[t] if lean is None or first else lean.weights(t, q, rot_w_all[t]),
                                 hard_points=hard_points[t] if cfg.lock_stance else None,
                                 hard_rotations=hard_rots[t] if cfg.lock_stance else None)
            iterations = ik.config.first_iterations if first else (ik.config.iterations if t > 10 else 6)
            if trunk_limit is not None and not first:
                iterations = trunk_limit.iterations_for(q, iterations)
            q_prev = q
            q = ik.solve(q, frame, q, dt=1e3 if first else dt, iterations=iterations,
                         q_before=qs[t - 2] if t >= 2 else None)
            held.record(t, points_t[n_kp:], hard_points[t, n_kp:] & cfg.lock_stance)
            q = held.settle(t, q_prev, q, frame, 1e3 if first else dt, iterations, qs[t - 2] if t >= 2 else None)
            if guard is not None and not first:
                q = guard.check(t, q_prev, q, frame, dt, iterations, qs[t - 2] if t >= 2 else None)
            if pins is not None and not first:
                q = pins.repair(t, q_prev, q, points_t[n_kp:], hard_points[t, n_kp:], iterations)
            if relief is not None:
                q = relief.relieve(t, q)
            qs[t] = q
        extra: dict[str, object] = {
            "dropped_leading_frames": skip, "marker_set": ms.name, "segment_ratios": ratios, "root_ratio": root_ratio,
            "source": str(file), "floor_height_m": floor, "time_scale": cfg.time_scale, "marker_dropouts": dropouts,
            "keypoint_invalid_frames": invalid}
        if relief is not None:
            extra["torque_relief"] = relief.report()
        if pins is not None:
            extra["pin_repair"] = pins.report()
        if guard is not None:
            extra["held_release"] = guard.report()
        if lean is not None:
            extra["trunk_lean"] = lean.report()
        if trunk_limit is not None:
            extra["trunk_limit"] = trunk_limit.report()
        fps = n / (time.perf_counter() - start)
        extra.update(_feasibility(robot, qs, rate, cfg.velocity_limit or robot.velocity_limits,
                                    robot.effort_limits, cfg.time_scale))
        traj, render = self._assemble(motion, robot, qs, rate, ik, tgt, point_kps, soles, stance, vmax, extra, held)
        speed = ctx.extra_path("retarget_speed.json")  # wall-clock: kept out of the (deterministic) artifact
        if speed is not None:
            speed.write_text(json.dumps({"frames": n, "frames_per_s": fps}) + "\n")
        return traj, lambda final: render(final, ctx)

    def _assemble(self, motion: Motion, robot: Robot, qs: np.ndarray, rate: float, ik: FrameIK, tgt: np.ndarray,
                  point_kps: list[str], soles: list[tuple[np.ndarray, np.ndarray]], stance: np.ndarray,
                  vmax: float, extra: dict[str, object], held: HeldSoles | None = None
                  ) -> tuple[RobotTrajectory, Callable[[RobotTrajectory, StageContext], RobotTrajectory]]:
        n = len(qs)
        errors = np.empty((n, len(point_kps)))
        reached = np.empty((n, len(point_kps), 3))
        sole_pos = np.empty((2, n, 3))
        sole_rot = np.empty((2, n, 3, 3))
        for t in range(n):
            pos, rot = ik.placements(qs[t])
            reached[t] = pos[: len(point_kps)]
            sole_pos[:, t] = pos[len(point_kps):]
            sole_rot[:, t] = rot[:2]
        errors[:] = np.linalg.norm(reached - tgt, axis=-1)  # every frame at once (the same numbers)
        if held is not None:
            extra = {**extra, **held.report(sole_pos)}
        joints = qs[:, 7:]
        chs = chains(robot, point_kps)
        limited = tuple(int(j) for j in np.flatnonzero(((joints <= robot.lower + 1e-6)
                                                         | (joints >= robot.upper - 1e-6)).any(axis=0)))
        feet = [*point_kps, *FEET]  # the soles' targets stand for the human's feet (the ankles' angles)
        feet_tgt = np.concatenate([tgt, np.stack([soles[0][0], soles[1][0]], axis=1)], axis=1)
        feet_at = np.concatenate([reached, np.swapaxes(sole_pos, 0, 1)], axis=1)
        feet_chains = chains(robot, feet)
        own, world = human_and_world_angles(robot, qs, feet, feet_tgt, feet_at, feet_chains, limited)
        human = (limited, own, world)
        report = quality_report(keypoints=point_kps, errors=errors, joint_pos=joints, joint_names=robot.joint_names,
                                lower=robot.lower, upper=robot.upper, rate=rate, sole_pos=sole_pos,
                                sole_rot=sole_rot, sole_size=robot.description.feet.sole_size, stance=stance,
                                chains=chs, keypoint_targets=tgt, keypoint_positions=reached,
                                targets=robot_targets(robot), velocity_limit=vmax, human_angles=human,
                                trunk=(lambda: trunk_model(robot, point_kps, chs)) if extra.get("feasible") else None,
                                kinematics=Kinematics(robot, qs),
                                lead_frames=round(self.config.touchdown_time * motion.rate)
                                if self.config.lock_stance else 0)
        report.update({**extra, "frames": n})
        unreachable = extra.get("time_scale_unreachable")
        if isinstance(unreachable, dict) and "note" in unreachable:
            hint = "" if self.config.torque_relief == "on" else (
                "; torque_relief = \"on\" (or time_scale = 0, which turns it on) solves such poses again with the "
                "static torques held under the limit")
            report["notes"].append(unreachable["note"] + hint)
        fit_error = np.sqrt(np.mean(errors**2, axis=1))
        quat_xyzw = qs[:, 3:7]
        traj = RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate,
                               base_pos=qs[:, :3], base_quat=quat_xyzw[:, [3, 0, 1, 2]], joint_pos=joints,
                               fit_error=fit_error, report=report)
        cfg = self.config

        def render(final: RobotTrajectory, ctx: StageContext) -> RobotTrajectory:
            """retarget_quality.png and retarget.mp4 of this solve, with ``final``'s report (the search's entries
            included); ``final`` with the video's entry added to its report."""
            path = ctx.extra_path("retarget_quality.png") if cfg.plot else None
            if path is not None:
                plot_report(path, rate=rate, fit_error=fit_error, report=dict(final.report), sole_pos=sole_pos,
                            stance=stance, title=f"{robot.name} from {Path(str(extra['source'])).name}")
            video = ctx.extra_path("retarget.mp4") if cfg.video else None
            if video is None:
                return final
            from pipeline.render import StickFigure, bones_between, render_video, rendering_available

            if not rendering_available():
                entry: dict[str, object] = {
                    "file": None, "why": "no offscreen OpenGL (set MUJOCO_GL=egl or install libosmesa6)"}
            else:
                result = render_video(robot, qs, video, fps=rate, points=tgt, size=(cfg.video_width, cfg.video_height),
                                      max_fps=cfg.video_fps, figure=StickFigure(tgt, bones=bones_between(point_kps)))
                entry = {"file": result.path.name, "frames": result.frames, "backend": result.backend}
            return dataclasses.replace(final, report={**final.report, "video": entry})

        return traj, render


def _feasibility(robot: Robot, qs: np.ndarray, rate: float, velocity_limit: feasibility.Limit,
                 effort_limit: feasibility.Limit, time_scale: float) -> dict[str, object]:
    """Report entries: does the output pass :mod:`pipeline.robot.feasibility` (per-joint limits: the robot's
    ``velocity_limits`` / ``effort_limits``), and the time scale it needs."""
    from pipeline.robot import feasibility

    if not (np.all(np.isfinite(velocity_limit)) and np.all(np.isfinite(effort_limit))):
        return {"feasible": None, "time_scale_needed": None}
    bad, need = feasibility.assess(robot, qs, rate, velocity_limit, effort_limit)
    out: dict[str, object] = {
        "feasible": bad is None, "feasibility": "ok" if bad is None else bad.message(),
        "time_scale_needed": time_scale * need["time_scale"],
        "time_scale_needed_by": {"velocity": time_scale * need["velocity"], "torque": time_scale * need["torque"]}}
    if not math.isfinite(need["torque"]):
        out["time_scale_unreachable"] = held_still_overload(robot, qs, rate, effort_limit)
    return out


def _posture_joints(robot: Robot) -> list[str]:
    """Joints pulled towards the stand pose: robot.toml [retarget] posture_joints, else the usual twist joints."""
    table = robot.description.extra.get("retarget", {})
    if "posture_joints" in table:
        names = list(table["posture_joints"])
        unknown = sorted(set(names) - set(robot.joint_names))
        if unknown:
            raise DataError(f"{robot.description.folder / 'robot.toml'}: [retarget] posture_joints names unknown "
                            f"joints {unknown}; joints are {', '.join(robot.joint_names)}")
        return names
    return [j for j in robot.joint_names if j.endswith(("_hip_yaw", "_hip_roll", "_ankle_roll"))]


def robot_option(robot: Robot, key: str, value: float | str, default: float = 0.0) -> float:
    """An "auto" option's value for ``robot``: robot.toml ``[retarget] key`` (a number >= 0), else ``default``; a
    number given is kept."""
    if value != "auto":
        return float(value)
    found = robot.description.extra.get("retarget", {}).get(key, default)
    if not (isinstance(found, float | int) and not isinstance(found, bool) and 0 <= found < math.inf):
        raise DataError(f"{robot.description.folder / 'robot.toml'}: [retarget] {key} = {found!r} must be a number "
                        ">= 0 (0: off)")
    return float(found)


def _whole(robot: Robot, key: str, value: int | str) -> int:
    """:func:`robot_option` of a whole-number option (robot.toml's value checked to be one)."""
    found = robot_option(robot, key, value)
    if found != int(found):
        raise DataError(f"{robot.description.folder / 'robot.toml'}: [retarget] {key} = {found:g} must be a whole "
                        "number >= 0 (0: off)")
    return int(found)


def robot_targets(robot: Robot) -> dict[str, float]:
    """Quality targets: robot.toml [retarget.targets] over the defaults (HOAP-2-sized)."""
    return {**TARGETS, **robot.description.extra.get("retarget", {}).get("targets", {})}


def _leading_outliers(points: dict[str, np.ndarray], factor: float = 20.0, limit: int = 5) -> int:
    """Frames at the start that jump far more than the motion ever moves per frame afterwards."""
    stacked = np.stack(list(points.values()), axis=1)  # (T, P, 3)
    if len(stacked) < 10:
        return 0
    step = np.linalg.norm(np.diff(stacked, axis=0), axis=-1).max(axis=1)  # (T-1,)
    typical = float(np.median(step[limit:])) + 1e-6
    skip = 0
    while skip < limit and step[skip] > factor * typical:
        skip += 1
    return skip


def _fill_invalid(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Hold the last valid value over invalid frames (their IK weight is zero); error if never valid."""
    if not valid.any():
        raise DataError("a keypoint is never valid in this motion; check its markers")
    out = np.array(points)
    idx = np.where(valid, np.arange(len(valid)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(valid))
    idx[:first] = first
    return np.asarray(out[idx])


def _tilt_deg(points: dict[str, np.ndarray]) -> np.ndarray:
    """(T,) [deg] the angle of the pelvis-to-chest line of ``points`` from the vertical (0 without a chest)."""
    if "chest" not in points or "pelvis" not in points:
        return np.zeros(len(next(iter(points.values()))))
    up = points["chest"] - points["pelvis"]
    return np.asarray(np.degrees(np.arccos(np.clip(up[:, 2] / np.maximum(np.linalg.norm(up, axis=-1), 1e-12),
                                                   -1.0, 1.0))))


def _pelvis_rotation(human: dict[str, np.ndarray]) -> np.ndarray:
    """(T, 3, 3) pelvis frame: left from the hips, up towards the chest, forward = left × up."""
    left = human["left_hip"] - human["right_hip"]
    up = human["chest"] - human["pelvis"]
    up = up / np.linalg.norm(up, axis=-1, keepdims=True)
    forward = np.cross(left, up)
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    left = np.cross(up, forward)
    return np.stack([forward, left, up], axis=-1)


@hookimpl
def synergy_retargeters() -> list[type[Retargeter]]:
    return [RileyRetargeter]
