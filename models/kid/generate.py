#!/usr/bin/env python3
"""Generate the made-up "kid" humanoid: ``kid.xml`` (MJCF) and ``robot.toml``.

The committed ``kid.xml`` and ``robot.toml`` are what the pipeline reads; this script records how they
were made. Every number below is a design choice for a test robot (see README.md): nothing comes from
a real product. Inertias are those of solid primitives (boxes, capsules, a sphere) of the given mass.

Usage: python models/kid/generate.py [-o OUTPUT_DIR]   (default: this folder)
"""

from __future__ import annotations

import argparse
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]
HERE = Path(__file__).resolve().parent

# ---- Dimensions [m] (pelvis frame: x forward, y left, z up; origin at the waist joints) ----------------
HIP_Y, HIP_Z = 0.05, -0.06  # hip joint centres (yaw, roll and pitch axes meet there)
THIGH, SHANK = 0.25, 0.25  # hip -> knee, knee -> ankle
ANKLE_HEIGHT = 0.06  # ankle joint centre above the sole bottom
SOLE = (0.16, 0.08, 0.02)  # sole plate: length (x), width (y), thickness (z)
SOLE_X = 0.02  # sole centre ahead of the ankle axis
SHOULDER_Y, SHOULDER_Z = 0.14, 0.25  # shoulder joint centres above the waist
UPPER_ARM, FOREARM = 0.21, 0.20  # shoulder -> elbow, elbow -> wrist (the `hand` keypoint)
HEAD_Z, HEAD_R = 0.32, 0.06  # head sphere centre above the waist, radius

# ---- Masses [kg]: 20.0 in all -----------------------------------------------------------------------
MASS = {"pelvis": 1.8, "waist_yaw_link": 0.2, "torso": 5.0, "head": 1.0,
        "hip_yaw_link": 0.25, "hip_roll_link": 0.4, "thigh": 1.8, "shank": 1.2, "ankle_link": 0.25,
        "foot_housing": 0.3, "sole": 0.3,
        "shoulder_link": 0.25, "upper_arm": 0.7, "forearm": 0.4, "hand": 0.15}  # fmt: skip

# ---- Joints: (lower, upper) [rad] of the left side; the right side mirrors yaw and roll -------------
RANGE = {"hip_yaw": (-0.6, 1.2), "hip_roll": (-0.4, 0.7), "hip_pitch": (-1.9, 0.6), "knee": (-0.02, 2.4),
         "ankle_pitch": (-1.1, 1.1), "ankle_roll": (-0.45, 0.45), "waist_yaw": (-1.2, 1.2),
         "waist_pitch": (-0.4, 1.2), "shoulder_pitch": (-3.0, 1.0), "shoulder_roll": (-0.2, 2.8),
         "elbow": (-2.4, 0.0)}  # fmt: skip
MIRRORED = ("hip_yaw", "hip_roll", "shoulder_roll")
# Servo: position gain kp [N m/rad], velocity gain kv [N m s/rad], torque limit [N m].
SERVO = {"hip_yaw": (150.0, 3.0, 40.0), "hip_roll": (400.0, 8.0, 40.0), "hip_pitch": (400.0, 8.0, 40.0),
         "knee": (400.0, 8.0, 40.0), "ankle_pitch": (400.0, 8.0, 40.0), "ankle_roll": (300.0, 6.0, 40.0),
         "waist_yaw": (200.0, 4.0, 40.0), "waist_pitch": (400.0, 8.0, 40.0),
         "shoulder_pitch": (80.0, 1.6, 15.0), "shoulder_roll": (80.0, 1.6, 15.0),
         "elbow": (80.0, 1.6, 15.0)}  # fmt: skip
ARMATURE = {"leg": 0.02, "arm": 0.01}  # kg m^2 reflected rotor inertia (default class / arm class)
DAMPING = {"leg": 0.5, "arm": 0.2}  # N m s/rad joint viscous damping
VELOCITY_LIMIT = 8.0  # rad/s, every joint (robot.toml [limits])
CONTACT = {"contype": "1", "conaffinity": "0", "priority": "1", "friction": "1.0 0.005 0.0001",
           "solref": "0.005 1", "solimp": "0.95 0.99 0.001"}  # fmt: skip
# Joint groups of robot.toml [groups] (by joint function; the side prefix l_/r_ is added).
LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM = ("shoulder_pitch", "shoulder_roll", "elbow")
WAIST = ("waist_yaw", "waist_pitch")
# The punch (robot.toml [tasks.punch]): its distances are stated for HOAP-2's arm (shoulder -> elbow 0.101 m, elbow
# -> hand 0.100 m; models/hoap2/hoap2.xml) and scale with this arm; the ready-pose IK starts with the upper arm
# 0.8 rad forward and the elbow bent 1.2 rad (HOAP-2's start, in kid's joint signs: negative pitch is forward).
HOAP2_ARM = 0.101 + 0.100
READY_ARM = {"shoulder_pitch": -0.8, "shoulder_roll": 0.0, "elbow": -1.2}
# Stand pose: knees bent 0.4 rad with the shank and thigh tilted equally (foot flat), arms hanging down.
STAND = {"hip_pitch": -0.2, "knee": 0.4, "ankle_pitch": -0.2, "elbow": -0.2}


def fmt(*values: float) -> str:
    """Format numbers compactly; tiny round-off becomes 0."""
    return " ".join(f"{0.0 if abs(v) < 1e-12 else v:.9g}" for v in values)


@dataclass
class Inertial:
    mass: float
    com: Vec
    tensor: Vec  # 3x3 about the CoM, body axes

    @staticmethod
    def box(mass: float, pos: tuple[float, float, float], half: tuple[float, float, float]) -> Inertial:
        x, y, z = (2 * h for h in half)
        return Inertial(mass, np.array(pos, float), np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * mass / 12)

    @staticmethod
    def capsule_z(mass: float, pos: tuple[float, float, float], radius: float, length: float) -> Inertial:
        """Solid capsule along z: cylinder of ``length`` between the hemisphere centres, uniform density."""
        r, h = radius, length
        v_cyl, v_sph = math.pi * r * r * h, 4 / 3 * math.pi * r**3
        m_c, m_s = mass * v_cyl / (v_cyl + v_sph), mass * v_sph / (v_cyl + v_sph)
        axial = m_c * r * r / 2 + m_s * 2 * r * r / 5
        transverse = m_c * (h * h / 12 + r * r / 4) + m_s * (2 * r * r / 5 + h * h / 4 + 3 * h * r / 8)
        return Inertial(mass, np.array(pos, float), np.diag([transverse, transverse, axial]))

    @staticmethod
    def sphere(mass: float, pos: tuple[float, float, float], radius: float) -> Inertial:
        return Inertial(mass, np.array(pos, float), np.eye(3) * 2 / 5 * mass * radius**2)

    @staticmethod
    def combine(parts: list[Inertial]) -> Inertial:
        """Rigidly attached parts merged with the parallel-axis theorem."""
        mass = sum(p.mass for p in parts)
        com = sum((p.mass * p.com for p in parts), np.zeros(3)) / mass
        tensor = np.zeros((3, 3))
        for p in parts:
            d = p.com - com
            tensor += p.tensor + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return Inertial(mass, com, tensor)


class Builder:
    def __init__(self) -> None:
        self.joint_order: list[str] = []
        self.ranges: dict[str, tuple[float, float]] = {}
        self.total_mass = 0.0

    def body(self, parent: ET.Element, name: str, pos: tuple[float, float, float], parts: list[Inertial],
             ) -> ET.Element:
        el = ET.SubElement(parent, "body", name=name, pos=fmt(*pos))
        inertial = Inertial.combine(parts)
        ev = np.linalg.eigvalsh(inertial.tensor)
        if ev[0] <= 0 or ev[0] + ev[1] < ev[2] - 1e-12:
            raise SystemExit(f"{name}: inertia not positive definite or violates the triangle inequality")
        self.total_mass += inertial.mass
        t = inertial.tensor
        ET.SubElement(el, "inertial", pos=fmt(*inertial.com), mass=fmt(inertial.mass),
                      fullinertia=fmt(t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]))
        return el

    def hinge(self, el: ET.Element, side: str, function: str, axis: str) -> str:
        name = f"{side}_{function}" if side else function
        lo, hi = RANGE[function]
        if side == "r" and function in MIRRORED:
            lo, hi = -hi, -lo
        effort = SERVO[function][2]
        attrs = {"name": name, "axis": axis, "range": fmt(lo, hi), "actuatorfrcrange": fmt(-effort, effort)}
        if function.startswith(("shoulder", "elbow")):
            attrs["class"] = "kid_arm"
        el.insert(0, ET.Element("joint", attrs))
        self.joint_order.append(name)
        self.ranges[name] = (lo, hi)
        return name


def geom(el: ET.Element, name: str, kind: str, size: tuple[float, ...], pos: tuple[float, float, float] | None = None,
         fromto: tuple[float, ...] | None = None, cls: str | None = None) -> None:
    attrs = {"name": name, "type": kind, "size": fmt(*size)}
    if pos is not None:
        attrs["pos"] = fmt(*pos)
    if fromto is not None:
        attrs["fromto"] = fmt(*fromto)
    if cls is not None:
        attrs["class"] = cls
    ET.SubElement(el, "geom", attrs)


def site(el: ET.Element, name: str, pos: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    ET.SubElement(el, "site", name=name, pos=fmt(*pos))


def capsule_part(mass: float, z0: float, z1: float, radius: float) -> Inertial:
    return Inertial.capsule_z(mass, (0.0, 0.0, (z0 + z1) / 2), radius, abs(z1 - z0))


def leg(b: Builder, pelvis: ET.Element, s: str) -> None:
    y = HIP_Y if s == "l" else -HIP_Y
    yaw = b.body(pelvis, f"{s}_hip_yaw_link", (0.0, y, HIP_Z),
                 [Inertial.box(MASS["hip_yaw_link"], (0.0, 0.0, 0.0), (0.03, 0.03, 0.02))])
    b.hinge(yaw, s, "hip_yaw", "0 0 1")
    roll = b.body(yaw, f"{s}_hip_roll_link", (0.0, 0.0, 0.0),
                  [Inertial.box(MASS["hip_roll_link"], (0.0, 0.0, 0.0), (0.035, 0.03, 0.03))])
    b.hinge(roll, s, "hip_roll", "1 0 0")
    thigh_r, shank_r = 0.045, 0.04
    thigh = b.body(roll, f"{s}_thigh", (0.0, 0.0, 0.0), [capsule_part(MASS["thigh"], -0.04, -0.20, thigh_r)])
    b.hinge(thigh, s, "hip_pitch", "0 1 0")
    geom(thigh, f"{s}_thigh_col", "capsule", (thigh_r,), fromto=(0, 0, -0.04, 0, 0, -0.20))
    site(thigh, f"{s}_hip_site")
    shank = b.body(thigh, f"{s}_shank", (0.0, 0.0, -THIGH), [capsule_part(MASS["shank"], -0.04, -0.20, shank_r)])
    b.hinge(shank, s, "knee", "0 1 0")
    geom(shank, f"{s}_shank_col", "capsule", (shank_r,), fromto=(0, 0, -0.04, 0, 0, -0.20))
    site(shank, f"{s}_knee_site")
    ankle = b.body(shank, f"{s}_ankle_link", (0.0, 0.0, -SHANK),
                   [Inertial.box(MASS["ankle_link"], (0.0, 0.0, 0.0), (0.025, 0.03, 0.025))])
    b.hinge(ankle, s, "ankle_pitch", "0 1 0")
    sole_half = (SOLE[0] / 2, SOLE[1] / 2, SOLE[2] / 2)
    sole_c = (SOLE_X, 0.0, -ANKLE_HEIGHT + SOLE[2] / 2)
    housing_half = (0.045, 0.035, (ANKLE_HEIGHT - SOLE[2]) / 2)
    housing_c = (0.0, 0.0, -housing_half[2])
    foot = b.body(ankle, f"{s}_foot", (0.0, 0.0, 0.0), [Inertial.box(MASS["foot_housing"], housing_c, housing_half),
                                                       Inertial.box(MASS["sole"], sole_c, sole_half)])
    b.hinge(foot, s, "ankle_roll", "1 0 0")
    geom(foot, f"{s}_foot_col", "box", housing_half, pos=housing_c)
    geom(foot, f"{s}_sole_geom", "box", sole_half, pos=sole_c, cls="sole")
    site(foot, f"{s}_ankle_site")
    site(foot, f"{s}_sole", (SOLE_X, 0.0, -ANKLE_HEIGHT))
    # 1 mm margin: box-plane contact points lie on the box edges and must fall inside the touch site.
    ET.SubElement(foot, "site", name=f"{s}_sole_touch_site", type="box", pos=fmt(*sole_c),
                  size=fmt(*(h + 0.001 for h in sole_half)))


def arm(b: Builder, torso: ET.Element, s: str) -> None:
    y = SHOULDER_Y if s == "l" else -SHOULDER_Y
    pitch = b.body(torso, f"{s}_shoulder_link", (0.0, y, SHOULDER_Z),
                   [Inertial.box(MASS["shoulder_link"], (0.0, 0.0, 0.0), (0.025, 0.025, 0.025))])
    b.hinge(pitch, s, "shoulder_pitch", "0 1 0")
    upper_r, fore_r = 0.035, 0.03
    upper = b.body(pitch, f"{s}_upper_arm", (0.0, 0.0, 0.0),
                   [capsule_part(MASS["upper_arm"], -0.03, -0.18, upper_r)])
    b.hinge(upper, s, "shoulder_roll", "1 0 0")
    geom(upper, f"{s}_upper_arm_col", "capsule", (upper_r,), fromto=(0, 0, -0.03, 0, 0, -0.18))
    site(upper, f"{s}_shoulder_site")
    hand_half, hand_c = (0.035, 0.012, 0.04), (0.0, 0.0, -FOREARM - 0.04)
    fore = b.body(upper, f"{s}_forearm", (0.0, 0.0, -UPPER_ARM),
                  [capsule_part(MASS["forearm"], -0.03, -0.17, fore_r), Inertial.box(MASS["hand"], hand_c, hand_half)])
    b.hinge(fore, s, "elbow", "0 1 0")
    geom(fore, f"{s}_forearm_col", "capsule", (fore_r,), fromto=(0, 0, -0.03, 0, 0, -0.17))
    geom(fore, f"{s}_hand_col", "box", hand_half, pos=hand_c)
    site(fore, f"{s}_elbow_site")
    site(fore, f"{s}_hand", (0.0, 0.0, -FOREARM))


def stand_height() -> float:
    """Pelvis height with both sole bottoms at z = 0 in the stand pose (planar leg: pitch joints only).

    Rounded down to 1e-12 m, so that the soles touch the floor (distance <= 0) from the first step.
    """
    hip, knee = STAND["hip_pitch"], STAND["knee"]
    assert abs(hip + knee + STAND["ankle_pitch"]) < 1e-12, "stand pose must keep the foot flat"
    exact = -HIP_Z + THIGH * math.cos(hip) + SHANK * math.cos(hip + knee) + ANKLE_HEIGHT
    return math.floor(exact * 1e12) / 1e12


def stand_angles(joint_order: list[str]) -> dict[str, float]:
    return {name: value for name in joint_order for k, value in STAND.items() if name.endswith(k)}


def build() -> tuple[ET.Element, Builder]:
    b = Builder()
    root = ET.Element("mujoco", model="kid")
    root.append(ET.Comment(" Generated by models/kid/generate.py. A made-up test robot, not a real product: "
                           "see README.md. "))
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    ET.SubElement(root, "option", timestep="0.001", integrator="implicitfast")
    # A named class (childclass of the pelvis) so that the defaults do not leak into scene.xml.
    default = ET.SubElement(ET.SubElement(root, "default"), "default", {"class": "kid"})
    ET.SubElement(default, "joint", armature=fmt(ARMATURE["leg"]), damping=fmt(DAMPING["leg"]))
    ET.SubElement(default, "geom", CONTACT | {"rgba": "0.85 0.55 0.2 1"})
    ET.SubElement(default, "site", size="0.005", rgba="1 0.3 0.3 0.5", group="4")
    ET.SubElement(ET.SubElement(default, "default", {"class": "sole"}), "geom", rgba="0.1 0.1 0.1 1")
    arm_class = ET.SubElement(default, "default", {"class": "kid_arm"})
    ET.SubElement(arm_class, "joint", armature=fmt(ARMATURE["arm"]), damping=fmt(DAMPING["arm"]))

    world = ET.SubElement(root, "worldbody")
    # qpos0 (body pos) stands on the floor with straight legs; Pinocchio ignores a free-joint body's pos.
    zero_z = -HIP_Z + THIGH + SHANK + ANKLE_HEIGHT
    pelvis_half = (0.06, 0.09, 0.045)
    pelvis = b.body(world, "pelvis", (0.0, 0.0, zero_z),
                    [Inertial.box(MASS["pelvis"], (0.0, 0.0, -0.03), pelvis_half)])
    pelvis.set("childclass", "kid")
    pelvis.insert(0, ET.Element("freejoint", name="root"))
    geom(pelvis, "pelvis_col", "box", pelvis_half, pos=(0.0, 0.0, -0.03))
    site(pelvis, "pelvis_site")
    site(pelvis, "hips_mid_site", (0.0, 0.0, HIP_Z))
    leg(b, pelvis, "l")
    leg(b, pelvis, "r")
    waist = b.body(pelvis, "waist_yaw_link", (0.0, 0.0, 0.0),
                   [Inertial.box(MASS["waist_yaw_link"], (0.0, 0.0, 0.0), (0.04, 0.04, 0.015))])
    b.hinge(waist, "", "waist_yaw", "0 0 1")
    torso_half, torso_c = (0.07, 0.10, 0.12), (0.0, 0.0, 0.135)
    torso = b.body(waist, "torso", (0.0, 0.0, 0.0), [Inertial.box(MASS["torso"], torso_c, torso_half),
                                                     Inertial.sphere(MASS["head"], (0.0, 0.0, HEAD_Z), HEAD_R)])
    b.hinge(torso, "", "waist_pitch", "0 1 0")
    geom(torso, "torso_col", "box", torso_half, pos=torso_c)
    geom(torso, "head_col", "sphere", (HEAD_R,), pos=(0.0, 0.0, HEAD_Z))
    site(torso, "chest_site", (0.0, 0.0, SHOULDER_Z))  # midpoint of the shoulder joint centres
    site(torso, "head_site", (0.0, 0.0, HEAD_Z))
    arm(b, torso, "l")
    arm(b, torso, "r")

    actuator = ET.SubElement(root, "actuator")
    for name in b.joint_order:
        function = name.removeprefix("l_").removeprefix("r_")
        kp, kv, effort = SERVO[function]
        ET.SubElement(actuator, "position", {"class": "kid"}, name=name, joint=name, kp=fmt(kp), kv=fmt(kv),
                      ctrlrange=fmt(*b.ranges[name]), forcerange=fmt(-effort, effort))  # fmt: skip
    sensor = ET.SubElement(root, "sensor")
    for s in "lr":
        ET.SubElement(sensor, "touch", name=f"{s}_sole_touch", site=f"{s}_sole_touch_site")

    angles = stand_angles(b.joint_order)
    q = [angles.get(name, 0.0) for name in b.joint_order]
    keyframe = ET.SubElement(root, "keyframe")
    ET.SubElement(keyframe, "key", name="stand", qpos=f"0 0 {stand_height():.12f} " + fmt(1, 0, 0, 0, *q), ctrl=fmt(*q))
    return root, b


def toml_list(names: list[str]) -> str:
    return "[" + ", ".join(f'"{n}"' for n in names) + "]"


def groups_toml(joint_order: list[str]) -> str:
    """The [groups] table: each group's joints in model order."""
    side = {s: {k: [f"{s}_{f}" for f in fs if f"{s}_{f}" in joint_order] for k, fs in (("leg", LEG), ("arm", ARM))}
            for s in "lr"}
    groups = {"left_leg": side["l"]["leg"], "right_leg": side["r"]["leg"], "legs": side["l"]["leg"] + side["r"]["leg"],
              "left_arm": side["l"]["arm"], "right_arm": side["r"]["arm"], "arms": side["l"]["arm"] + side["r"]["arm"],
              "waist": list(WAIST), "upper_body": list(WAIST) + side["l"]["arm"] + side["r"]["arm"]}
    return "\n".join(f"{name} = {toml_list(names)}" for name, names in groups.items())


def robot_toml(b: Builder) -> str:
    angles = stand_angles(b.joint_order)
    joints = "\n".join(f"{name} = {fmt(value)}" for name, value in angles.items())
    ready = "\n".join(f"r_{function} = {fmt(value)}" for function, value in READY_ARM.items())
    scale = (UPPER_ARM + FOREARM) / HOAP2_ARM
    effort = max(s[2] for s in SERVO.values())
    return f'''# Generated by models/kid/generate.py. A made-up test robot, not a real product: see README.md.
name = "kid"
description = "kid: made-up kid-size test humanoid (1.0 m, {b.total_mass:.1f} kg), {len(b.joint_order)} joints"
mjcf = "kid.xml"            # kinematics + dynamics (Pinocchio and MuJoCo)
scene = "scene.xml"         # simulation scene (MuJoCo) including mjcf
base_body = "pelvis"
base_joint = "root"

[feet]
left_sole_site = "l_sole"
right_sole_site = "r_sole"
left_sole_geom = "l_sole_geom"
right_sole_geom = "r_sole_geom"
sole_size = [{fmt(SOLE[0])}, {fmt(SOLE[1])}]       # x (forward), y (lateral) [m]

[frames]                       # semantic keypoint -> site name (used by retargeting)
pelvis = "hips_mid_site"      # midpoint of the hip joint centres
chest = "chest_site"          # midpoint of the shoulder joint centres
head = "head_site"            # head sphere centre
left_hip = "l_hip_site"
right_hip = "r_hip_site"
left_knee = "l_knee_site"
right_knee = "r_knee_site"
left_ankle = "l_ankle_site"
right_ankle = "r_ankle_site"
left_foot = "l_sole"          # sole bottom centre, axes of the foot (x forward, z up)
right_foot = "r_sole"
left_shoulder = "l_shoulder_site"
right_shoulder = "r_shoulder_site"
left_elbow = "l_elbow_site"
right_elbow = "r_elbow_site"
left_hand = "l_hand"          # wrist
right_hand = "r_hand"

[groups]                       # joint groups the code asks for (lists of joint names); kid has no hand joints
{groups_toml(b.joint_order)}

[tasks.punch]                  # the ball punch (plugins/punch): which arm punches, and its fist
arm = "right_arm"             # [groups] key: the punching arm's joints
hand = "right_hand"           # [frames] key: the hand the punch moves
shoulder = "right_shoulder"   # [frames] key: the start pose holds the fist below this shoulder
fist_geom = "r_hand_col"      # collision geom whose most forward point places the ball
length_scale = {scale:.6f}    # arm {fmt(UPPER_ARM + FOREARM)} m / HOAP-2's {fmt(HOAP2_ARM)} m (the punch's lengths)

[tasks.punch.ready_arm]        # joint name -> angle [rad]: the start of the ready-pose IK on the arm
{ready}

[tasks.squat]
plot_joints = ["r_hip_pitch", "r_knee", "r_ankle_pitch", "waist_pitch", "r_shoulder_pitch", "r_elbow"]

[poses.stand]
base_pos = [0.0, 0.0, {stand_height():.12f}]   # pelvis position [m]: both sole bottoms at z = 0 (FK)
base_quat = [1.0, 0.0, 0.0, 0.0]     # w x y z

[poses.stand.joints]           # joint name -> angle [rad]; joints not listed are 0 (arms hang down at 0)
{joints}

[limits]
velocity = {VELOCITY_LIMIT}     # rad/s, every joint (a design choice)
effort = {effort}      # N·m, legs and waist (arms: 15 N·m in kid.xml); a design choice

[retarget]                     # read by the riley retargeter
posture_joints = ["l_hip_yaw", "l_hip_roll", "l_ankle_roll", "r_hip_yaw", "r_hip_roll", "r_ankle_roll"]
[retarget.targets]             # quality targets scaled from HOAP-2's by the leg length (0.50 m / 0.20 m)
keypoint_rms_m = 0.0375
penetration_max_mm = 5.0
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output-dir", type=Path, default=HERE, help="folder for kid.xml and robot.toml")
    args = parser.parse_args()
    root, b = build()
    ET.indent(root, space="  ")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "kid.xml").write_text(ET.tostring(root, encoding="unicode") + "\n")
    (args.output_dir / "robot.toml").write_text(robot_toml(b))
    print(f"{len(b.joint_order)} joints; total mass {b.total_mass:.6f} kg; stand pelvis height {stand_height():.12f} m")
    print(f"wrote kid.xml and robot.toml in {args.output_dir}")


if __name__ == "__main__":
    main()
