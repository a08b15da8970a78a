"""Unseen-clip robustness (issue #19): riley on held-out-like variants of the shared clips, one row per variant.

The maintainers retarget clips nobody here has seen (a CMU punch C3D, a 53-marker Vicon squat whose waist marker
drops out for 405 frames and whose marker set a new user wrote with ``synergy markerset draft``, a long CMU jump BVH
that starts 1.9 cm below the floor). This benchmark makes such clips from the shared ones (``../shared/data/mocap``,
provenance in its PROVENANCE.md; the same files as the repository's ``data/`` and ``tests/data/``, which are read
when the shared folder is absent):

- ``floor+2cm`` / ``floor-2cm``: every marker shifted up / down 2 cm; ``starts-below``: down 2 cm and the first
  second a further 1.9 cm lower, blended back over 0.25 s (the jump BVH's first frames);
- ``drop-waist-400`` / ``drop-knee-400`` / ``drop-wrist-400``: one marker missing for 400 consecutive frames (fewer
  on a shorter clip: all but 30 frames at each end); ``drop-2waist-400``: two waist markers of one side so;
  ``gaps``: every marker missing in random 5-20 frame gaps (about 3 % of its frames, seed 0);
- ``prefix`` / ``vendor`` / ``sparse``: the labels renamed (``Lab07:`` before each; ``Left``/``Right`` spelled out
  with an underscore, as another vendor writes them; the vendor names with 10 markers removed, as a sparser lab has;
  ``motive``: OptiTrack Motive-style words, ``WaistLFront``, ``LKneeOut``, ``BackTop``) and the marker set the
  one ``synergy markerset draft`` writes for the clip, with no hand edit; ``squat-new-user``: the squat as the
  held-out one (vendor names, drafted set, the left front-waist marker lost in 405 frames);
- ``bvh-x1.2`` / ``bvh-cm`` / ``bvh-root+30``: the BVH file rewritten with every offset and root translation 1.2
  times as long (a taller subject), in centimetres instead of CMU units, and with the root 30 cm higher (file units);
- ``speed-0.5x`` / ``speed-2x``: resampled (linear interpolation at the clip's own rate) to play half / twice as fast.

Each variant is retargeted on HOAP-2 with ``time_scale = 0`` (the search for the smallest feasible time scale) and
its output run through the hardware preflight (joint limits, velocity and torque; ZMP left out). A row prints the
quality report's figures and the targets met or missed: RMS over the reachable frames ≤ 1.5 cm, foot skate mean
≤ 5 mm/frame, penetration ≤ 2 mm, 0 limit violations, no joint at a position limit *where the human is not beyond
it* in more than ``LIMIT_SHARE_TARGET`` of the frames (the quality report's ``joint_limit_human``,
:mod:`plugins.riley.limits`: ``art``, the largest share of frames a joint sits at a limit with the human's angle
inside the robot's range or unknown, and that joint; a joint at a limit because the demonstrator bends further than
the robot can, or because the robot's upstream joints cannot follow the human's (``upstream_beyond``: HOAP-2's trunk
cannot lean sideways), is a real limit, not a miss), the preflight passed at the reported time scale. ``lim`` is the
share of the joint most often at a limit (beside it), ``hum`` the share of its frames at the limit where the human is
beyond it, ``any`` the frames with any joint at a limit (the issue's "joint at a position limit" column).
``slip`` is the held soles' corner slip (mm/frame, rotation included: the largest horizontal motion of a sole corner
between consecutive stance frames, beside ``skate``, the centre's), ``tilt`` the larger sole's 99th percentile of its
tilt from the floor over the human's stance frames (degrees, touchdown leads included; :mod:`plugins.riley.quality`);
neither is a target. The summary counts the rows meeting every target and, per target, the rows missing it.

    python -m benchmarks.retarget_unseen [frames=1500] [only=SUBSTRING] [json=1] [limb_reach=SHARE]
        [trunk_lean_share=SHARE] [trunk_limit_iterations=N]

``frames`` caps each clip's length (the first frames; 0: whole clips), ``only`` keeps the rows whose name holds
the substring, ``json=1`` prints one JSON line per row instead of the table (with the reach report's split of the
reachable frames' error, ``reach_error``, and its trunk fit, ``trunk``), ``limb_reach`` sets riley's option (0: off,
the retarget before it; default riley's), as ``trunk_lean_share`` and ``trunk_limit_iterations`` (0: the retarget before
:mod:`plugins.riley.trunk_limit`) do theirs.

Figures (``docs/results/retarget_unseen_hoap2_*.jsonl``): 48/60 at e6ca2b4 (misses: the 7 jump twist variants'
reachable RMS 2.27-2.73 cm, the 4 karate ones' 1.55-1.56, limits on the sparse jump twist and the 2x squat); 59/60 at
cc8d7f8: the keypoints riding on the pelvis share its stance legs' limits (karate 1.27-1.28 cm, retargets unchanged)
and the soles' orientation is let go in a flip's flight (riley ``flight_tilt``: jump twist 1.41-1.46 cm at time
scales 12.7-13.1); left: the 2x squat's waist at its lower limit in 10 % of frames with the human inside the range.
59/60 at 9536e0c (a sole on the floor supports the pelvis as a stance does; the same outputs): jump twist 1.37-1.40
cm, karate 1.26-1.27. Those support classes (50e93be-9536e0c) rested on no cause measured in the frame; 52/60 at
3d6d9c8, the same outputs (a supporting leg's joint at a limit excludes a keypoint riding on the pelvis only where it
blocks the way its error points, a sole on the floor only a keypoint above its target; the trunk class on every
report): the 7 jump twist variants miss their reachable RMS again, 1.53-1.56 cm (1.82-1.95 with the classes of
e6ca2b4 only, column ``e6ca``), karate 1.43-1.44 (1.55-1.56), the squat 0.77-0.93 (1.17-1.30); the 2x squat's
limits as before. RMS within 1.5 cm in 53/60, with e6ca2b4's classes only in 49/60. da8429a: the same rows at
riley's defaults; with ``trunk_lean_share=0.5`` (:mod:`plugins.riley.trunk_lean`, opt-in) 60/60, the jump twist
variants at 1.31-1.32 cm but found at 14.1-17.1 (12.7-13.1), the squat's 2x at 1.8 (1.2) with its limits met.
52d5704 (the search bisects below its first pass, riley ``bisect_time_scale = 2``): defaults 52/60 (the same
misses; time scales found summed 268.0 -> 219.2, jump twist variants 8.2-12.9, karate 6.0-6.1); ``trunk_lean_share=0.5``
59/60 (jump twist 1.32-1.35 cm at 7.6-9.1; the 2x squat found at 1.2 misses its limits again; docs/results/
time_scale_search_52d5704.md). Since then HOAP-2's robot.toml sets ``trunk_lean_share = 0.5`` (riley's "auto"), so
the defaults give that 59/60 row on HOAP-2; ``trunk_lean_share=0`` gives the 52/60 one. 3455309 (riley
``trunk_limit_iterations = 6``: a frame starting with the waist at a limit gets 6 Gauss–Newton steps, the damped
steps' lag having left it there; :mod:`plugins.riley.trunk_limit`, docs/results/squat2x_waist_limit_3455309.md): 60/60,
the 2x squat at 1.2 with its waist at the limit in 10.1 % of frames (11.0), artefact share 9.4 % (10.4); scales summed
210.3 -> 213.3 (the jump twist variants 9.1 -> 9.3 and one 7.6 -> 9.6: the try at 1 needs 17.5-18.2 instead of
17.1, and the bisection's first midpoint follows; reachable RMS 1.31-1.35 cm), every other row within 0.1. Since
0ffcca7 HOAP-2's robot.toml no longer sets it (29 % of the karate retarget's CPU, issue #24's 3x): the defaults give
the 59/60 row again, ``trunk_limit_iterations=6`` the 60/60 one.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._data import REPO, clip
from benchmarks.retarget_quality import _ingest
from pipeline.artifacts import Motion
from pipeline.errors import SynergyError
from pipeline.stages import StageContext

SHARED = REPO.parent / "shared" / "data" / "mocap"
LIMIT_SHARE_TARGET = 0.10
"""The most of a clip's frames one joint may sit at a position limit where the human is not beyond it ("no joint
living at a limit" the demonstration does not reach)."""
TARGETS = ("rms", "skate", "penetration", "violations", "limits", "preflight")
CMU, PIG, SQUAT, BVH = ("cmu_basketball_dribble_shoot.c3d", "btk_pig_fullbody_walk.c3d",
                        "addbiomech_subject4_squats1.trc", "cmu_12_01_walk.bvh")
JUMP, KARATE = "cmu_85_02_jumptwist.c3d", "cmu_135_02_karate_empi.c3d"
WAIST = {CMU: "RFWT", JUMP: "LFWT", PIG: "LASI", SQUAT: "L.ASIS", KARATE: "LFWT"}
WAIST2 = {CMU: ("RFWT", "RBWT"), KARATE: ("LFWT", "LBWT"), PIG: ("LASI", "LPSI")}
KNEE = {CMU: "LKNE", JUMP: "RKNE", PIG: "LKNE", SQUAT: "L_knee"}
WRIST = {CMU: "LWRA", KARATE: "RWRA", PIG: "RWRB", SQUAT: "L_wrist_radius"}
SPARSE = ("LFHD", "RFHD", "LBHD", "RBHD", "T10", "STRN", "RBAK", "RBAC", "LTHI", "RTHI", "LWRB", "RWRB",
          "LFIN", "RFIN", "LUPA", "RUPA")
"""Markers a sparser lab leaves out, in order (the first 10 the clip has are removed)."""


def shared_clip(name: str) -> Path:
    """``name`` in ../shared/data/mocap (any subfolder), else the repository's copy."""
    hits = sorted(SHARED.glob(f"*/{name}")) if SHARED.is_dir() else []
    return hits[0] if hits else clip(name)


def cut(motion: Motion, frames: int) -> Motion:
    """The first ``frames`` frames (0: all)."""
    if not frames or len(motion.markers) <= frames:
        return motion
    return dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])


def shifted(motion: Motion, dz: float, below: float = 0.0) -> Motion:
    """Every marker ``dz`` [m] up; the first second a further ``below`` down, blended back over 0.25 s."""
    n, rate = len(motion.markers), motion.rate
    t = np.arange(n) / rate
    ramp = np.clip((1.25 - t) / 0.25, 0.0, 1.0)
    z = dz - below * ramp
    markers = np.array(motion.markers)
    markers[..., 2] += z[:, None]
    return dataclasses.replace(motion, markers=markers)


def dropped(motion: Motion, label: str, frames: int) -> Motion:
    """``label`` missing in ``frames`` consecutive frames from frame 30 (at most all but 30 at each end)."""
    k = motion.labels.index(label)
    n = len(motion.markers)
    stop = min(30 + frames, n - 30)
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    markers[30:stop, k], valid[30:stop, k] = np.nan, False
    return dataclasses.replace(motion, markers=markers, valid=valid)


def dropped_both(motion: Motion, labels: tuple[str, str], frames: int = 400) -> Motion:
    """Both ``labels`` missing in the same ``frames`` consecutive frames (:func:`dropped`)."""
    return dropped(dropped(motion, labels[0], frames), labels[1], frames)


def gaps(motion: Motion, share: float = 0.03, seed: int = 0) -> Motion:
    """Every marker missing in random 5-20 frame gaps covering about ``share`` of its frames."""
    rng = np.random.default_rng(seed)
    n, k = motion.valid.shape
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    for col in range(k):
        for _ in range(max(1, round(share * n / 12.5))):
            length = int(rng.integers(5, 21))
            start = int(rng.integers(0, max(1, n - length)))
            markers[start:start + length, col], valid[start:start + length, col] = np.nan, False
    return dataclasses.replace(motion, markers=markers, valid=valid)


def vendor_name(label: str) -> str:
    """Another vendor's spelling: ``LKNE`` -> ``Left_KNE``, ``L.ASIS`` -> ``Left_ASIS``, ``r_knee`` ->
    ``Right_knee``."""
    m = re.match(r"^([LlRr])([._]?)(.+)$", label)
    if m is None or (not m.group(2) and not m.group(3)[:1].isupper()):
        return label
    return ("Left_" if m.group(1) in "Ll" else "Right_") + m.group(3)


MOTIVE = {"FWT": "Waist{s}Front", "BWT": "Waist{s}Back", "ASI": "Waist{s}Front", "PSI": "Waist{s}Back",
          "KNE": "{s}KneeOut", "ANK": "{s}AnkleOut", "HEE": "{s}Heel", "TOE": "{s}ToeIn", "MT5": "{s}ToeOut",
          "SHO": "{s}ShoulderTop", "ELB": "{s}ElbowOut", "WRA": "{s}WristOut", "WRB": "{s}WristIn",
          "FIN": "{s}HandOut", "UPA": "{s}UArmHigh", "FRM": "{s}FArm", "THI": "{s}Thigh", "SHN": "{s}Shin",
          "TIB": "{s}Shin", "FHD": "{s}HeadFront", "BHD": "{s}HeadBack", "BAK": "Back{s}", "BAC": "Back{s}"}
"""OptiTrack Motive-style names of the Vicon-style abbreviations (``LKNE`` -> ``LKneeOut``, ``LFWT`` ->
``WaistLFront``); ``C7`` -> ``BackTop``, ``CLAV`` -> ``Chest``, others kept."""


def motive_name(label: str) -> str:
    """``label`` as OptiTrack Motive's skeleton markers are named (:data:`MOTIVE`)."""
    if label in ("C7", "CLAV"):
        return {"C7": "BackTop", "CLAV": "Chest"}[label]
    if len(label) == 4 and label[0] in "LR" and label[1:] in MOTIVE:
        return MOTIVE[label[1:]].format(s=label[0])
    return label


def renamed(motion: Motion, rename: Callable[[str], str], remove: int = 0) -> Motion:
    """Labels renamed by ``rename``; the first ``remove`` of :data:`SPARSE` the clip has left out."""
    gone = [lab for lab in SPARSE if lab in motion.labels][:remove]
    keep = [k for k, lab in enumerate(motion.labels) if lab not in gone]
    return dataclasses.replace(motion, labels=tuple(rename(motion.labels[k]) for k in keep),
                               markers=motion.markers[:, keep], valid=motion.valid[:, keep])


def resampled(motion: Motion, speed: float) -> Motion:
    """Played ``speed`` times as fast at the same rate (linear interpolation; a sample is valid where both
    neighbours are)."""
    n = len(motion.markers)
    t = np.arange(0.0, n - 1, speed)
    i = np.minimum(t.astype(int), n - 2)
    w = (t - i)[:, None, None]
    markers = (1 - w) * motion.markers[i] + w * motion.markers[i + 1]
    valid = motion.valid[i] & motion.valid[i + 1]
    markers[~valid] = np.nan
    return dataclasses.replace(motion, markers=markers, valid=valid)


def bvh_variant(source: Path, out: Path, scale: float = 1.0, root_up: float = 0.0) -> Path:
    """``source`` rewritten with every OFFSET and the root's translation channels times ``scale`` and the root
    ``root_up`` file units higher (along Y, the cgspeed files' up axis)."""
    lines = source.read_text().splitlines()
    motion_at = next(i for i, line in enumerate(lines) if line.strip() == "MOTION")
    out_lines = []
    for line in lines[:motion_at]:
        parts = line.split()
        if parts and parts[0] == "OFFSET":
            line = "OFFSET " + " ".join(f"{float(v) * scale:.6f}" for v in parts[1:])
        out_lines.append(line)
    out_lines += lines[motion_at:motion_at + 3]
    for line in lines[motion_at + 3:]:
        values = line.split()
        if values:
            xyz = [float(v) * scale for v in values[:3]]
            xyz[1] += root_up
            line = " ".join([f"{v:.6f}" for v in xyz] + values[3:])
        out_lines.append(line)
    out.write_text("\n".join(out_lines) + "\n")
    return out


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    make: Callable[[Path], tuple[Motion, str]]
    """Given a temporary folder: the motion and the marker set to retarget it with."""


def _drafted(motion: Motion, folder: Path, name: str) -> str:
    """The path of the marker set ``synergy markerset draft`` writes for ``motion`` (no hand edit)."""
    from plugins.riley.draft import draft

    path = folder / f"{name}.toml"
    path.write_text(draft(motion).text)
    return str(path)


def variants(frames: int) -> Iterator[Variant]:
    def base(name: str) -> Motion:
        return cut(_ingest(shared_clip(name)), frames)

    def plain(clip_name: str, tag: str, change: Callable[[Motion], Motion]) -> Variant:
        return Variant(f"{clip_name.split('.')[0]} {tag}", lambda _: (change(base(clip_name)), "auto"))

    def drafted(clip_name: str, tag: str, change: Callable[[Motion], Motion]) -> Variant:
        def make(folder: Path) -> tuple[Motion, str]:
            motion = change(base(clip_name))
            return motion, _drafted(motion, folder, f"{clip_name.split('.')[0]}_{tag}")
        return Variant(f"{clip_name.split('.')[0]} {tag}", make)

    def bvh(tag: str, scale: float, root_up: float) -> Variant:
        def make(folder: Path) -> tuple[Motion, str]:
            path = bvh_variant(shared_clip(BVH), folder / f"bvh_{tag}.bvh", scale, root_up)
            return cut(_ingest(path), frames), "auto"
        return Variant(f"{BVH.split('.')[0]} {tag}", make)

    for name in (CMU, JUMP, KARATE, PIG, SQUAT, BVH):
        yield plain(name, "as shipped", lambda m: m)
    for name in (CMU, PIG, SQUAT, BVH):
        yield plain(name, "floor+2cm", lambda m: shifted(m, 0.02))
        yield plain(name, "floor-2cm", lambda m: shifted(m, -0.02))
        yield plain(name, "starts-below", lambda m: shifted(m, -0.02, 0.019))
    for part, table in (("waist", WAIST), ("knee", KNEE), ("wrist", WRIST)):
        for name, label in table.items():
            yield plain(name, f"drop-{part}-400 ({label})", functools.partial(dropped, label=label, frames=400))
    for name, (one, two) in WAIST2.items():
        yield plain(name, f"drop-2waist-400 ({one}, {two})", functools.partial(dropped_both, labels=(one, two)))
    for name in (CMU, PIG, SQUAT):
        yield plain(name, "gaps", gaps)
    for name in (CMU, JUMP, PIG):
        yield drafted(name, "prefix", lambda m: renamed(m, lambda lab: "Lab07:" + lab))
        yield drafted(name, "vendor", lambda m: renamed(m, vendor_name))
        yield drafted(name, "sparse", lambda m: renamed(m, vendor_name, remove=10))
        yield drafted(name, "motive", lambda m: renamed(m, motive_name))
    yield drafted(SQUAT, "vendor", lambda m: renamed(m, vendor_name))
    yield drafted(SQUAT, "squat-new-user", lambda m: renamed(dropped(m, "L.ASIS", 405), vendor_name))
    yield bvh("bvh-x1.2", 1.2, 0.0)
    yield bvh("bvh-cm", 100 * 0.0254 / 0.45, 0.0)
    yield bvh("bvh-root+30", 1.0, 0.3 / (0.0254 / 0.45))
    for name in (CMU, SQUAT, BVH):
        yield plain(name, "speed-0.5x", lambda m: resampled(m, 0.5))
        yield plain(name, "speed-2x", lambda m: resampled(m, 2.0))


def evaluate(motion: Motion, marker_set: str, limb_reach: float | None = None,
             options: dict[str, float] | None = None) -> dict[str, Any]:
    """Retarget (``time_scale = 0``; riley's ``limb_reach`` and the other ``options`` where given, else its
    defaults), preflight, and the row's figures and targets met."""
    from pipeline.bridge.preflight import Limits, preflight
    from pipeline.robot import load_robot
    from plugins.riley import RileyConfig, RileyRetargeter

    robot = load_robot("hoap2")
    ctx = StageContext(robot_name="hoap2", show_progress=False)
    cfg = RileyConfig(plot=False, time_scale=0.0, marker_set=marker_set)
    if limb_reach is not None:
        cfg = dataclasses.replace(cfg, limb_reach=limb_reach)
    for key, value in (options or {}).items():
        cfg = dataclasses.replace(cfg, **{key: value})  # type: ignore[arg-type]
    cpu = time.process_time()
    traj = RileyRetargeter(cfg).retarget(motion, ctx)
    search_cpu_s = time.process_time() - cpu
    rep = traj.report
    try:
        preflight(traj, robot, Limits(velocity=robot.velocity_limits, effort=robot.effort_limits, check_zmp=False))
        verdict = "pass"
    except SynergyError as err:
        verdict = f"refused: {err}"
    shares = rep["joint_limit_share"]
    top = next(iter(shares.items()), ("-", 0.0))
    human = rep.get("joint_limit_human", {})
    unexplained = {k: v["at_limit"] * (1.0 - v["human_beyond"] - v.get("upstream_beyond", 0.0))
                   for k, v in human.items()}
    art = max(unexplained.items(), key=lambda kv: kv[1], default=("-", 0.0))
    reach = rep["reach"]["reachable_rms_m"]
    old = rep["reach"].get("reachable_rms_m_e6ca2b4")
    row: dict[str, Any] = {
        "frames": traj.n_frames, "marker_set": rep["marker_set"], "rms_cm": rep["keypoint_rms_m"] * 100,
        "reachable_rms_cm": float("inf") if reach is None else reach * 100,
        "reachable_rms_e6ca2b4_cm": float("inf") if old is None else old * 100,
        "reachable_rms_without_cm": {k: None if v is None else v * 100
                                     for k, v in rep["reach"].get("reachable_rms_m_without", {}).items()},
        "class_frames": rep["reach"].get("class_frames"),
        "skate_mm": rep["foot_skate_mean_mm"], "penetration_mm": rep["penetration_max_mm"],
        "corner_slip_mm": rep["corner_slip_mean_mm"], "corner_slip_max_mm": rep["corner_slip_max_mm"],
        "stance_tilt_deg": rep["stance_tilt_deg"],
        "tilt_p99_deg": max(t["p99"] for t in rep["stance_tilt_deg"].values()),
        "violations": rep["joint_limit_violations"], "limit_joint": top[0], "limit_share": top[1],
        "frames_at_a_limit": rep["frames_at_a_limit_share"],
        "limit_human_beyond": human.get(top[0], {}).get("human_beyond", float("nan")),
        "artefact_joint": art[0], "artefact_share": art[1],
        "joint_limit_human": human, "reach_error": rep["reach"]["reachable_error"], "trunk": rep["reach"].get("trunk"),
        "floor_m": rep["floor_height_m"], "time_scale": rep["time_scale"],
        "scales_in_search": [t["time_scale"] for t in rep.get("time_scale_search", [])],
        "time_scale_bracket": rep.get("time_scale_bracket"), "search_cpu_s": round(search_cpu_s, 2),
        "preflight": verdict,
        "dropouts_unrebuilt": {k: v["frames_missing"] - v["frames_rebuilt"] for k, v in rep["marker_dropouts"].items()
                               if v["frames_missing"] > v["frames_rebuilt"]},
        "keypoints_invalid": {k: v["frames"] for k, v in rep["keypoint_invalid_frames"].items()},
    }
    row["met"] = {"rms": row["reachable_rms_cm"] <= 1.5, "skate": row["skate_mm"] <= 5.0,
                  "penetration": row["penetration_mm"] <= 2.0, "violations": row["violations"] == 0,
                  "limits": row["artefact_share"] <= LIMIT_SHARE_TARGET, "preflight": verdict == "pass"}
    return row


def run(frames: int = 1500, only: str = "", limb_reach: float | None = None,
        options: dict[str, float] | None = None) -> Iterator[dict[str, Any]]:
    with tempfile.TemporaryDirectory(prefix="retarget_unseen_") as tmp:
        for variant in variants(frames):
            if only and only not in variant.name:
                continue
            start = time.perf_counter()
            try:
                motion, marker_set = variant.make(Path(tmp))
                row = evaluate(motion, marker_set, limb_reach, options)
            except SynergyError as err:  # the clip is refused: one line, a miss of every target
                row = {"error": str(err).splitlines()[0], "met": dict.fromkeys(TARGETS, False)}
            yield {"variant": variant.name, **row, "wall_s": time.perf_counter() - start}


def table_row(row: dict[str, Any]) -> str:
    missed = [t for t in TARGETS if not row["met"][t]]
    verdict = "all met" if not missed else "MISSED " + ",".join(missed)
    if "error" in row:
        return f"{row['variant']:<44} ERROR {row['error'][:150]}"
    pre = "" if row["preflight"] == "pass" else f" [{row['preflight'][:90]}]"
    extra = ""
    if row["dropouts_unrebuilt"] or row["keypoints_invalid"]:
        extra = f" unrebuilt {row['dropouts_unrebuilt']} invalid {row['keypoints_invalid']}"
    return (f"{row['variant']:<44} {row['frames']:5d} {row['marker_set'][:18]:<18} {row['rms_cm']:5.2f} "
            f"{row['reachable_rms_cm']:5.2f} {row['reachable_rms_e6ca2b4_cm']:5.2f} {row['skate_mm']:5.2f} "
            f"{row['penetration_mm']:5.2f} {row['corner_slip_mm']:5.2f} {row['tilt_p99_deg']:4.0f} "
            f"{row['violations']:3d} {row['frames_at_a_limit']:4.0%} {row['limit_share']:4.0%} "
            f"{row['limit_joint'][:16]:<16} {row['limit_human_beyond']:4.0%} {row['artefact_share']:4.0%} "
            f"{row['artefact_joint'][:16]:<16} "
            f"{row['floor_m']:+.3f} {row['time_scale']:4.2f} {verdict}{pre}{extra}")


def main(args: list[str]) -> None:
    opts = dict(a.split("=", 1) for a in args if "=" in a)
    frames, only, as_json = int(opts.get("frames", 1500)), opts.get("only", ""), opts.get("json", "0") == "1"
    print(f"# riley on HOAP-2, held-out-like variants (frames <= {frames or 'all'}); targets: reachable RMS <= 1.5 cm, "
          f"skate <= 5 mm/frame, penetration <= 2 mm, 0 violations, no joint at a limit where the human is not "
          f"beyond it in > {LIMIT_SHARE_TARGET:.0%} of frames, preflight passed at the time scale found", flush=True)
    if not as_json:
        print(f"{'variant':<44} {'T':>5} {'marker set':<18} {'RMS':>5} {'reach':>5} {'e6ca':>5} {'skate':>5} "
              f"{'pen':>5} {'slip':>5} {'tilt':>4} "
              f"{'vio':>3} {'any':>4} {'lim':>4} {'joint at limit':<16} {'hum':>4} {'art':>4} {'artefact joint':<16} "
              f"{'floor':>6} {'ts':>4} verdict", flush=True)
    rows = []
    limb_reach = float(opts["limb_reach"]) if "limb_reach" in opts else None
    options: dict[str, float] = {k: float(opts[k]) for k in ("trunk_lean_share",) if k in opts}
    if "trunk_limit_iterations" in opts:
        options["trunk_limit_iterations"] = int(opts["trunk_limit_iterations"])
    for row in run(frames, only, limb_reach, options):
        rows.append(row)
        print(json.dumps(row) if as_json else table_row(row), flush=True)
    ok = sum(all(r["met"].values()) for r in rows)
    misses = {t: [r["variant"] for r in rows if not r["met"][t]] for t in TARGETS}
    old = sum(r.get("reachable_rms_e6ca2b4_cm", float("inf")) <= 1.5 for r in rows)
    print(f"# reachable RMS <= 1.5 cm in {len(rows) - len(misses['rms'])}/{len(rows)} variants; with the classes of "
          f"e6ca2b4 only (column e6ca) in {old}/{len(rows)}", flush=True)
    print(f"# summary: {ok}/{len(rows)} variants meet every target; missed: "
          + ("; ".join(f"{t} {len(v)} ({', '.join(v[:6])}{', ...' if len(v) > 6 else ''})"
                       for t, v in misses.items() if v) or "none"), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
