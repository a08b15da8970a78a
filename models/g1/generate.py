#!/usr/bin/env python3
"""Generate the Unitree G1 model ``g1.xml``, its scene ``scene.xml`` and ``robot.toml`` from the Menagerie files.

Input: ``upstream/g1_mjx.xml`` and ``upstream/scene_mjx.xml``, verbatim copies of the MuJoCo Menagerie's
``unitree_g1`` MJX model (BSD-3-Clause, Unitree Robotics; commits in ``UPSTREAM_COMMITS``). The output keeps the
kinematic tree, joint ranges, armatures, torque limits, masses and inertias unchanged and:

- drops the visual meshes (binary STL files that are not in this repository) and renders the collision
  primitives (capsules, spheres, the foot boxes) as visuals: they become group-1 geoms with an opaque colour;
- uses the foot box under each ankle-roll link as the sole (``left_foot_box_collision``), with the upstream
  ``left_foot`` / ``right_foot`` site at the centre of its bottom face;
- adds keypoint sites (hip, knee, ankle, shoulder, elbow, wrist centres, hips midpoint, chest, head);
- replaces the RL gains of the position actuators with the stiffer servo gains in ``SERVO`` and the MJX
  solver options with a 1 ms implicit-fast step;
- adds the ``stand`` keyframe: the upstream ``home`` keyframe's joint angles, with the pelvis height from
  forward kinematics so that both sole bottoms are at z = 0.

The scene keeps the upstream idea: geoms do not collide by default (contype = conaffinity = 0) and every contact
is an explicit pair; the three foot capsule–floor pairs are replaced by one sole box–floor pair per foot.

Usage: python models/g1/generate.py [-o OUTPUT_DIR]   (default: this folder)
"""

from __future__ import annotations

import argparse
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
UPSTREAM = HERE / "upstream"
UPSTREAM_COMMITS = {"g1_mjx.xml": "cfd91c5605e90f0b77860ae2278ff107366acc87",
                    "scene_mjx.xml": "f2e9fb62b7c9aa03b518be180b25d5b6a67972e2"}  # fmt: skip
SIDES = ("left", "right")
STAND_KEY = "home"  # the upstream keyframe used as the stand pose

# Position-servo gains per upstream joint class: kp [N m/rad], kv [N m s/rad] (kv = kp / 50). Chosen, not Unitree
# data: the ankle pitch stiffness of both feet (2 x 300) is above the gravity stiffness m g h (about 33 kg x 9.81 x
# 0.7 m = 230 N m/rad), and no joint sags more than a few hundredths of a radian in the stand pose.
SERVO = {"hip_pitch": (300.0, 6.0), "hip_roll": (300.0, 6.0), "hip_yaw": (150.0, 3.0), "knee": (400.0, 8.0),
         "ankle_pitch": (300.0, 6.0), "ankle_roll": (200.0, 4.0),
         "waist_yaw": (200.0, 4.0), "waist_roll": (300.0, 6.0), "waist_pitch": (300.0, 6.0),
         "shoulder_pitch": (80.0, 1.6), "shoulder_roll": (80.0, 1.6), "shoulder_yaw": (40.0, 0.8),
         "elbow": (60.0, 1.2), "wrist_roll": (20.0, 0.4), "wrist_pitch": (20.0, 0.4),
         "wrist_yaw": (20.0, 0.4)}  # fmt: skip
# Joint velocity limits [rad/s] of Unitree's g1_29dof_rev_1_0.urdf (<limit velocity>), by joint class (SOURCES.md).
VELOCITY = {"hip_pitch": 32.0, "hip_roll": 20.0, "hip_yaw": 32.0, "knee": 20.0, "ankle_pitch": 30.0,
            "ankle_roll": 30.0, "waist_yaw": 32.0, "waist_roll": 30.0, "waist_pitch": 30.0, "shoulder_pitch": 37.0,
            "shoulder_roll": 37.0, "shoulder_yaw": 37.0, "elbow": 37.0, "wrist_roll": 37.0, "wrist_pitch": 22.0,
            "wrist_yaw": 22.0}  # fmt: skip
COLLISION_RGBA = "0.7 0.7 0.72 1"  # the Menagerie's "silver" material
SOLE_RGBA = "0.2 0.2 0.2 1"  # the Menagerie's "black" material
SOLE_GEOM = "{side}_foot_box_collision"
SOLE_SITE = "{side}_foot"  # upstream site at the centre of the foot box's bottom face
# Keypoint sites on joint centres (site name, body): the body origin is the joint's position.
JOINT_SITES = [("{side}_hip_site", "{side}_hip_roll_link"), ("{side}_knee_site", "{side}_knee_link"),
               ("{side}_ankle_site", "{side}_ankle_pitch_link"),
               ("{side}_shoulder_site", "{side}_shoulder_roll_link"), ("{side}_elbow_site", "{side}_elbow_link"),
               ("{side}_wrist_site", "{side}_wrist_pitch_link")]  # fmt: skip
HEAD_GEOM = "head_collision"  # head_site: the centre of this sphere
REFERENCE_LEG = 0.20  # m, HOAP-2's hip -> ankle length; the riley quality targets scale with the leg length
REFERENCE_ARM = 0.201  # m, HOAP-2's shoulder -> hand length; [tasks.punch] length_scale is the ratio
REFERENCE_TARGETS = {"keypoint_rms_m": 0.015, "penetration_max_mm": 2.0}  # HOAP-2's (plugins/riley/quality.py)


def fmt(*values: float) -> str:
    """Numbers with 12 significant digits; round-off below 1e-12 becomes 0."""
    return " ".join(f"{0.0 if abs(v) < 1e-12 else v:.12g}" for v in values)


def by_name(root: ET.Element, tag: str, name: str, key: str = "name") -> ET.Element:
    """The element ``<tag key=name>`` (SystemExit when missing: the upstream file changed)."""
    for el in root.iter(tag):
        if el.get(key) == name:
            return el
    raise SystemExit(f"upstream model has no <{tag} {key}={name!r}>")


def class_attr(root: ET.Element, cls: str, tag: str, attr: str) -> str:
    """An attribute of ``<tag>`` in ``<default class=cls>``."""
    el = by_name(root, "default", cls, key="class").find(tag)
    if el is None or el.get(attr) is None:
        raise SystemExit(f"upstream default class {cls!r} has no <{tag} {attr}>")
    return str(el.get(attr))


def strip_meshes(root: ET.Element) -> None:
    """Remove the mesh assets and every visual (mesh) geom; the collision primitives stay."""
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "asset" or (child.tag in ("geom", "default") and child.get("class") == "visual"):
                parent.remove(child)


def restyle_defaults(root: ET.Element) -> None:
    """Collision primitives become visible (group 1, opaque); servo gains move from classes to the actuators."""
    world = root.find("worldbody")
    assert world is not None
    for geom in world.iter("geom"):
        geom.attrib.pop("rgba", None)  # the hands' translucent upstream colour: the class colour instead
    for default in root.iter("default"):
        cls = default.get("class")
        for child in list(default):
            if child.tag == "geom" and cls in ("collision", "foot_capsule"):
                child.set("group", "1")
                child.set("rgba", COLLISION_RGBA)
            elif child.tag == "geom" and cls == "foot_box":
                child.set("group", "1")
                child.set("rgba", SOLE_RGBA)
            elif child.tag == "position":
                for key in ("kp", "kv"):
                    child.attrib.pop(key, None)
                if not child.attrib:
                    default.remove(child)


def add_site(body: ET.Element, name: str, pos: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> None:
    """A keypoint site; inserted after the body's inertial and joint so the file reads in the usual order."""
    site = ET.Element("site", name=name, pos=fmt(*pos), size="0.01")
    index = max((i + 1 for i, c in enumerate(body) if c.tag in ("inertial", "joint", "freejoint")), default=0)
    body.insert(index, site)


def compile_model(root: ET.Element) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def local_point(model: mujoco.MjModel, data: mujoco.MjData, body: str, world: np.ndarray) -> np.ndarray:
    """A world point in a body's frame."""
    b = model.body(body).id
    return np.asarray(data.xmat[b].reshape(3, 3).T @ (world - data.xpos[b]))


def sole_bottom_height(root: ET.Element, joints: dict[str, float]) -> tuple[float, float]:
    """The lowest sole-site height [m] with the pelvis at the origin, and the largest sole tilt [rad]."""
    model = compile_model(root)
    data = mujoco.MjData(model)
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]  # MjData starts at qpos0, where the free joint is at the body's pos
    for name, value in joints.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    heights, tilts = [], []
    for side in SIDES:
        s = model.site(SOLE_SITE.format(side=side)).id
        heights.append(float(data.site_xpos[s][2]))
        tilts.append(math.acos(min(1.0, float(data.site_xmat[s].reshape(3, 3)[2, 2]))))
    return min(heights), max(tilts)


def stand_angles(scene: ET.Element, joint_order: list[str]) -> dict[str, float]:
    """Joint angles of the upstream ``home`` keyframe (qpos after the 7 free-joint numbers)."""
    key = by_name(scene, "key", STAND_KEY)
    qpos = [float(v) for v in str(key.get("qpos")).split()]
    if len(qpos) != 7 + len(joint_order):
        raise SystemExit(f"keyframe {STAND_KEY!r} has {len(qpos)} qpos values, expected {7 + len(joint_order)}")
    return dict(zip(joint_order, qpos[7:], strict=True))


def build() -> tuple[ET.Element, ET.Element, str]:
    """(g1.xml root, scene.xml root, robot.toml text)."""
    root = ET.parse(UPSTREAM / "g1_mjx.xml").getroot()
    scene_up = ET.parse(UPSTREAM / "scene_mjx.xml").getroot()
    root.set("model", "g1")
    root.insert(0, ET.Comment(f" Generated by models/g1/generate.py from the MuJoCo Menagerie's unitree_g1/g1_mjx.xml "
                              f"(commit {UPSTREAM_COMMITS['g1_mjx.xml']}). BSD-3-Clause, Copyright (c) 2016-2022 "
                              "HangZhou YuShu TECHNOLOGY CO.,LTD. (Unitree Robotics): see LICENSE and NOTICE. "
                              "Collision primitives only, rendered as visuals; see README.md. "))
    compiler = root.find("compiler")
    option = root.find("option")
    assert compiler is not None and option is not None
    compiler.attrib = {"angle": "radian", "autolimits": "true", "inertiafromgeom": "false"}
    option.attrib = {"timestep": "0.001", "integrator": "implicitfast"}
    for child in list(option):
        option.remove(child)
    option.text = None
    strip_meshes(root)
    restyle_defaults(root)

    world = root.find("worldbody")
    assert world is not None
    joint_class = {str(j.get("name")): j.get("class", "") for j in world.iter("joint")}
    joint_order = list(joint_class)
    for act in root.iter("position"):
        if act.get("joint"):
            kp, kv = SERVO[act.get("class", "")]
            act.set("kp", fmt(kp))
            act.set("kv", fmt(kv))

    # keypoint sites
    for side in SIDES:
        for site, body in JOINT_SITES:
            add_site(by_name(root, "body", body.format(side=side)), site.format(side=side))
    torso = by_name(root, "body", "torso_link")
    add_site(torso, "head_site", [float(v) for v in str(by_name(root, "geom", HEAD_GEOM).get("pos")).split()])
    pelvis = by_name(root, "body", "pelvis")
    model = compile_model(root)
    data = mujoco.MjData(model)
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    mujoco.mj_kinematics(model, data)

    def mid(site: str) -> np.ndarray:
        return np.asarray((data.site_xpos[model.site(site.format(side="left")).id]
                           + data.site_xpos[model.site(site.format(side="right")).id]) / 2)

    add_site(pelvis, "hips_mid_site", local_point(model, data, "pelvis", mid("{side}_hip_site")))
    add_site(torso, "chest_site", local_point(model, data, "torso_link", mid("{side}_shoulder_site")))

    # heights: q = 0 (body pos, MuJoCo's qpos0) and the stand keyframe
    zero_z, _ = sole_bottom_height(root, {})
    pelvis.set("pos", fmt(0.0, 0.0, -zero_z))
    angles = stand_angles(scene_up, joint_order)
    stand_z, tilt = sole_bottom_height(root, angles)
    if tilt > 1e-9:
        raise SystemExit(f"keyframe {STAND_KEY!r} does not keep the soles flat (tilt {tilt:.3g} rad)")
    base_z = math.floor(-stand_z * 1e12) / 1e12  # rounded down: the soles touch the floor from the first step
    keyframe = ET.SubElement(root, "keyframe")
    q = [angles[n] for n in joint_order]
    ET.SubElement(keyframe, "key", name="stand", qpos=f"0 0 {base_z:.12f} " + fmt(1, 0, 0, 0, *q), ctrl=fmt(*q))
    return root, scene(scene_up), robot_toml(root, joint_order, joint_class, angles, base_z)


def scene(upstream_scene: ET.Element) -> ET.Element:
    """Floor, light and the upstream contact pairs, with one sole box–floor pair per foot for the foot capsules."""
    out = ET.Element("mujoco", model="g1 scene")
    out.append(ET.Comment(" Generated by models/g1/generate.py from the MuJoCo Menagerie's unitree_g1/scene_mjx.xml "
                          f"(commit {UPSTREAM_COMMITS['scene_mjx.xml']}); BSD-3-Clause, Unitree Robotics. "))
    ET.SubElement(out, "include", file="g1.xml")
    ET.SubElement(out, "statistic", center="0 0 0.7", extent="1.2", meansize="0.02")
    visual = ET.SubElement(out, "visual")
    ET.SubElement(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    ET.SubElement(visual, "global", azimuth="140", elevation="-20")
    asset = upstream_scene.find("asset")
    assert asset is not None
    out.append(asset)
    world = ET.SubElement(out, "worldbody")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="floor", size="0 0 0.01", type="plane", material="groundplane")
    contact = ET.SubElement(out, "contact")
    pairs = upstream_scene.find("contact")
    assert pairs is not None
    foot_floor = None
    for pair in pairs:
        if pair.tag != "pair":
            continue
        geoms = {pair.get("geom1", ""), pair.get("geom2", "")}
        if "floor" in geoms and any("_foot" in g and g.endswith("_collision") for g in geoms):
            foot_floor = foot_floor or dict(pair.attrib)
            continue
        contact.append(pair)
    assert foot_floor is not None
    for i, side in enumerate(SIDES):
        attrs = {k: v for k, v in foot_floor.items() if k not in ("name", "geom1", "geom2")}
        pair = ET.Element("pair", {"name": f"{side}_sole_floor", "geom1": SOLE_GEOM.format(side=side),
                                   "geom2": "floor", **attrs})
        contact.insert(i, pair)
    return out


def robot_toml(root: ET.Element, joints: list[str], joint_class: dict[str, str], stand: dict[str, float],
               base_z: float) -> str:
    """robot.toml: feet, keypoint frames, stand pose, limits, joint groups and the riley settings."""
    model = compile_model(root)
    data = mujoco.MjData(model)
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    mujoco.mj_kinematics(model, data)

    def site(name: str) -> np.ndarray:
        return np.asarray(data.site_xpos[model.site(name).id])

    leg = float(np.linalg.norm(site("left_hip_site") - site("left_knee_site"))
                + np.linalg.norm(site("left_knee_site") - site("left_ankle_site")))
    arm_length = float(np.linalg.norm(site("right_shoulder_site") - site("right_elbow_site"))
                       + np.linalg.norm(site("right_elbow_site") - site("right_wrist_site")))
    scale = leg / REFERENCE_LEG
    size = [float(v) for v in class_attr(root, "foot_box", "geom", "size").split()]
    efforts = [float(class_attr(root, c, "joint", "actuatorfrcrange").split()[1]) for c in set(joint_class.values())]
    mass = float(model.body_subtreemass[model.body("pelvis").id])

    def names(*parts: str) -> str:
        return "[" + ", ".join(f'"{j}"' for j in joints if any(j.startswith(p) for p in parts)) + "]"

    legs = [f"{s}_{j}_joint" for s in SIDES for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch",
                                                         "ankle_roll")]  # fmt: skip
    assert all(j in joints for j in legs)
    arm = ("shoulder_", "elbow_", "wrist_")
    posture = [j for j in joints if j.endswith(("hip_yaw_joint", "hip_roll_joint", "ankle_roll_joint"))
               or "_wrist_" in j]
    pose = "\n".join(f"{n} = {fmt(v)}" for n, v in stand.items() if v != 0.0)
    # per joint: Unitree's URDF velocity by joint class, and the compiled MJCF's actuatorfrcrange (symmetric)
    frc = {j: model.jnt_actfrcrange[model.joint(j).id] for j in joints}
    assert all(lo == -hi and hi > 0 for lo, hi in frc.values()), frc
    velocity_rows = "\n".join(f"{j} = {float(VELOCITY[joint_class[j]])!r}" for j in joints)
    effort_rows = "\n".join(f"{j} = {float(frc[j][1])!r}" for j in joints)
    return f'''# Generated by models/g1/generate.py from the MuJoCo Menagerie's Unitree G1 (BSD-3-Clause, Unitree
# Robotics): see README.md and SOURCES.md. Do not edit by hand: change generate.py and run it again.
name = "g1"
description = "Unitree G1 humanoid (29 DoF, {mass:.2f} kg), collision primitives of the Menagerie's g1_mjx.xml"
mjcf = "g1.xml"             # kinematics + dynamics (Pinocchio and MuJoCo)
scene = "scene.xml"         # simulation scene (MuJoCo) including mjcf
base_body = "pelvis"
base_joint = "floating_base_joint"

[feet]
left_sole_site = "{SOLE_SITE.format(side="left")}"     # centre of the foot box's bottom face (upstream site)
right_sole_site = "{SOLE_SITE.format(side="right")}"
left_sole_geom = "{SOLE_GEOM.format(side="left")}"
right_sole_geom = "{SOLE_GEOM.format(side="right")}"
sole_size = [{fmt(2 * size[0])}, {fmt(2 * size[1])}]       # x (forward), y (lateral) [m]: the upstream foot box

[frames]                       # semantic keypoint -> site name (used by retargeting)
pelvis = "hips_mid_site"      # midpoint of the hip-roll joint centres
chest = "chest_site"          # midpoint of the shoulder-roll joint centres
head = "head_site"            # head sphere centre
left_hip = "left_hip_site"    # hip-roll joint centre
right_hip = "right_hip_site"
left_knee = "left_knee_site"
right_knee = "right_knee_site"
left_ankle = "left_ankle_site"  # ankle-pitch joint centre
right_ankle = "right_ankle_site"
left_foot = "{SOLE_SITE.format(side="left")}"         # sole bottom centre, axes of the foot (x forward, z up)
right_foot = "{SOLE_SITE.format(side="right")}"
left_shoulder = "left_shoulder_site"  # shoulder-roll joint centre
right_shoulder = "right_shoulder_site"
left_elbow = "left_elbow_site"
right_elbow = "right_elbow_site"
left_hand = "left_wrist_site"   # wrist-pitch joint centre (on the wrist-roll axis)
right_hand = "right_wrist_site"
left_palm = "left_palm"         # upstream palm site, 8 cm beyond the wrist-yaw joint
right_palm = "right_palm"

[poses.stand]                  # the Menagerie's "{STAND_KEY}" keyframe (scene_mjx.xml), pelvis height from FK
base_pos = [0.0, 0.0, {base_z:.12f}]   # pelvis position [m]: both sole bottoms at z = 0
base_quat = [1.0, 0.0, 0.0, 0.0]     # w x y z

[poses.stand.joints]           # joint name -> angle [rad]; joints not listed are 0
{pose}

[limits]                       # every joint is listed per joint below; the scalars are the defaults
velocity = {min(VELOCITY.values())}    # rad/s: the lowest per-joint limit of Unitree's URDF (hip roll, knee)
effort = {max(efforts)}     # N·m: the largest actuatorfrcrange (hip roll, knee)

[limits.velocity_per_joint]    # rad/s: <limit velocity> of Unitree's g1_29dof_rev_1_0.urdf (SOURCES.md)
{velocity_rows}

[limits.effort_per_joint]      # N·m: the joint's actuatorfrcrange in g1.xml (the Menagerie's, SOURCES.md)
{effort_rows}

[groups]                       # joint groups by body part (no hand joints: the 29-DoF G1 has none)
left_leg = {names("left_hip", "left_knee", "left_ankle")}
right_leg = {names("right_hip", "right_knee", "right_ankle")}
legs = {names("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")}
waist = {names("waist_")}
left_arm = {names(*("left_" + a for a in arm))}
right_arm = {names(*("right_" + a for a in arm))}
arms = {names(*(s + "_" + a for s in SIDES for a in arm))}
upper_body = {names("waist_", *(s + "_" + a for s in SIDES for a in arm))}

[tasks.punch]                  # the ball punch (plugins/punch): which arm punches, and its fist
arm = "right_arm"             # [groups] key: the punching arm's joints
hand = "right_hand"           # [frames] key: the hand the punch moves
shoulder = "right_shoulder"   # [frames] key: the start pose holds the fist below this shoulder
fist_geom = "right_hand_collision"  # collision capsule of the hand (upstream)
length_scale = {arm_length / REFERENCE_ARM:.6f}  # arm {arm_length:.4f} m / HOAP-2's {REFERENCE_ARM} m
servo_compliance = true       # targets offset by the servos' static deflection: uncompensated, the 33 kg robot
                              # sags on its ankle servos and rocks 5 cm (its fist hits the ball before the punch)

[tasks.punch.ready_arm]        # joint name -> angle [rad]: the start of the ready-pose IK on the arm
right_shoulder_pitch_joint = -0.8  # < 0 raises the arm forward (arms hang down at 0)
right_shoulder_roll_joint = 0
right_shoulder_yaw_joint = 0
right_elbow_joint = 0.37          # 1.2 rad of flexion, as HOAP-2's -1.2 (G1: 0 is a right angle, pi/2 straight)

[tasks.squat]
xi_gain = 5.0  # [1/s] the squat executor's null-space pull (xi_gain = "auto" reads it; robots that state none get 0):
               # G1's arms barely move its CoM, so they lie in the squat task's null space; in its 23-feature space
               # (every joint the clip moves) the minimum-||y_dot|| solution of eq. 5.7 is the minimum-norm one and
               # leaves them (0.29 of the human's range); eq. 5.8's null-space term, the dissertation's own, towards
               # the demonstration's posture at the same depth moves them as the human's (0.69; models/g1/README.md)
plot_joints = ["right_hip_pitch_joint", "right_knee_joint", "right_ankle_pitch_joint", "waist_pitch_joint",
               "right_shoulder_pitch_joint", "right_elbow_joint"]

[retarget]                     # read by the riley retargeter
posture_joints = [{", ".join(f'"{j}"' for j in posture)}]
relief_held_search = 5         # riley: relief re-solves hold the soles (docs/results/relief_held_search_347f94d.md)
relief_held_tolerance = 0.2    # [m] a relief step may leave a held sole this far off (2e-4: jump twist 53.7, not 34.9)
[retarget.targets]  # HOAP-2's targets x leg length / 0.20 m (hip-knee-ankle {leg:.4f} m)
keypoint_rms_m = {REFERENCE_TARGETS["keypoint_rms_m"] * scale:.4f}
penetration_max_mm = {REFERENCE_TARGETS["penetration_max_mm"] * scale:.1f}
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=str(__doc__).splitlines()[0])
    parser.add_argument("-o", "--output-dir", type=Path, default=HERE, help="folder for g1.xml, scene.xml, robot.toml")
    args = parser.parse_args()
    model, scene_root, toml = build()
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for name, root in (("g1.xml", model), ("scene.xml", scene_root)):
        ET.indent(root, space="  ")
        (args.output_dir / name).write_text(ET.tostring(root, encoding="unicode") + "\n")
    (args.output_dir / "robot.toml").write_text(toml)
    print(f"wrote g1.xml, scene.xml and robot.toml in {args.output_dir}")


if __name__ == "__main__":
    main()
