#!/usr/bin/env python3
"""Generate the HOAP-2 MJCF model ``hoap2.xml`` from ``hoap2_parameters.json``.

The committed ``hoap2.xml`` is the source of truth. This script records how it was made.
It uses only the numbers in the JSON: no meshes, no text from the Webots proto. Every
value that is inferred or changed here is listed in SOURCES.md.

Usage: python models/hoap2/generate.py [path/to/hoap2_parameters.json] [-o hoap2.xml]

Without a path it reads ``hoap2_parameters.json`` beside this script when one is there; the JSON is not
committed (it is derived from the Webots proto, whose licence forbids redistribution), so pass the path of
your copy. A missing or unreadable JSON is one line on stderr naming the file and what to pass (exit code 2);
nothing is written then.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]
Json = dict[str, Any]
Part = tuple[str, Vec, Vec]  # (JSON link name, offset, rotation) of a part welded into a body

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "hoap2_parameters.json"
"""The repository's own copy, when someone placed one beside the script (it is not committed)."""
REQUIRED_KEYS = frozenset({"links", "joints", "fixed_joints", "summary", "primary_source"})

# Webots joint number -> model joint name, in Webots nesting order (hip yaw -> pitch -> roll).
LEG = [(1, "hip_yaw"), (3, "hip_pitch"), (2, "hip_roll"), (4, "knee"), (5, "ankle_pitch"), (6, "ankle_roll")]
ARM = [(1, "shoulder_pitch"), (2, "shoulder_roll"), (3, "shoulder_yaw"), (4, "elbow")]

# ---- Inferred values (all documented in SOURCES.md) -------------------------------------
# Full box sizes [m] for the links that have a mass only (CoM kept at the joint centre).
BOX_ESTIMATE = {
    "hip_yaw_link": (0.035, 0.025, 0.03),  # cross-section of the pelvis hip bracket
    "hip_pitch_link": (0.043, 0.054, 0.03),  # the HIP_2 block at the hip centre
    "shoulder_pitch_link": (0.028, 0.08, 0.028),  # the shoulder cylinder (r 0.014, 0.08 long)
    "neck": (0.024, 0.024, 0.06),  # the neck cylinder (r 0.012, 0.06 long)
}
# Given tensors that are replaced by a box (JSON CoM kept): pelvis Ixx is implausible.
REPLACE_BY_BOX = {"pelvis": (0.037, 0.1335, 0.087)}  # BACK_BOX + hip brackets envelope
ARMATURE = 0.005  # kg m^2, reflected motor inertia
DAMPING = 0.05  # N m s/rad, joint viscous damping
KP, KV = 60.0, 0.6  # position servo gains [N m/rad], [N m s/rad]
# Contact: collide with the floor only (no self-collision); the robot's parameters win (priority).
CONTACT = {"contype": "1", "conaffinity": "0", "priority": "1", "friction": "1.0 0.005 0.0001",
           "solref": "0.005 1", "solimp": "0.95 0.99 0.001"}  # fmt: skip
STAND = {"hip_pitch": -0.1, "knee": 0.2, "ankle_pitch": -0.1, "shoulder_pitch": math.pi / 2}


def fmt(*values: float) -> str:
    """Format numbers compactly; tiny round-off becomes 0."""
    return " ".join(f"{0.0 if abs(v) < 1e-12 else v:.9g}" for v in values)


def rot(axis: Vec, angle: float) -> Vec:
    """Rotation matrix about a unit axis (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def rpy_matrix(rpy: list[float]) -> Vec:
    """URDF roll-pitch-yaw, snapped to a signed permutation (all JSON rotations are 90° multiples)."""
    x, y, z = np.eye(3)
    r = rot(z, rpy[2]) @ rot(y, rpy[1]) @ rot(x, rpy[0])
    snapped = np.round(r)
    assert np.allclose(r, snapped, atol=1e-4), "only axis-aligned fixed rotations are supported"
    return snapped


@dataclass
class Inertial:
    mass: float
    com: Vec
    tensor: Vec  # 3x3, about the CoM, in body axes

    def moved(self, offset: Vec, rotation: Vec) -> Inertial:
        return Inertial(self.mass, rotation @ self.com + offset, rotation @ self.tensor @ rotation.T)

    @staticmethod
    def box(mass: float, com: Vec, size: tuple[float, float, float]) -> Inertial:
        x, y, z = size
        return Inertial(mass, com, np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * mass / 12)

    @staticmethod
    def combine(parts: list[Inertial]) -> Inertial:
        """Merge rigidly attached parts (parallel-axis theorem)."""
        mass = sum(p.mass for p in parts)
        com = sum((p.mass * p.com for p in parts), np.zeros(3)) / mass
        tensor = np.zeros((3, 3))
        for p in parts:
            d = p.com - com
            tensor += p.tensor + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return Inertial(mass, com, tensor)


def link_inertial(link: Json) -> Inertial:
    kind = link["name"].removeprefix("l_").removeprefix("r_")
    com = np.array(link["com"], dtype=float)
    if kind in BOX_ESTIMATE:
        return Inertial.box(link["mass"], com, BOX_ESTIMATE[kind])
    if kind in REPLACE_BY_BOX:
        return Inertial.box(link["mass"], com, REPLACE_BY_BOX[kind])
    i = link["inertia_about_com"]
    tensor = np.array(
        [[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]]
    )
    return Inertial(link["mass"], com, tensor)


def check_inertial(name: str, inertial: Inertial) -> None:
    """Fail loudly (never fix silently) on a non-physical inertia; print the principal moments."""
    ev = np.linalg.eigvalsh(inertial.tensor)
    margin = ev[0] + ev[1] - ev[2]
    print(f"  {name:22s} m={inertial.mass:.6f}  principal={fmt(*ev)}  triangle margin={margin:.2e}")
    if ev[0] <= 0 or margin < -1e-12:
        raise SystemExit(f"{name}: inertia not positive definite or violates the triangle inequality")


class Builder:
    def __init__(self, data: Json) -> None:
        self.links: dict[str, Json] = {link["name"]: link for link in data["links"]}
        self.joints: dict[str, Json] = {j["name"]: j for j in data["joints"]}
        self.fixed: dict[str, Json] = {j["child"]: j for j in data["fixed_joints"]}
        self.joint_order: list[str] = []
        self.limits: dict[str, tuple[float, float, float]] = {}  # joint -> (lower, upper, effort)
        self.total_mass = 0.0

    def body(self, parent: ET.Element, name: str, pos: list[float], parts: list[Part]) -> ET.Element:
        """Add a body whose inertial merges the given (link, offset, rotation) parts."""
        el = ET.SubElement(parent, "body", name=name, pos=fmt(*pos))
        inertial = Inertial.combine([link_inertial(self.links[p]).moved(o, r) for p, o, r in parts])
        check_inertial(name, inertial)
        self.total_mass += inertial.mass
        t, com = inertial.tensor, inertial.com
        full = fmt(t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])
        ET.SubElement(el, "inertial", pos=fmt(*com), mass=fmt(inertial.mass), fullinertia=full)
        for part, offset, rotation in parts:
            self.geoms(el, part, offset, rotation)
        return el

    def geoms(self, el: ET.Element, part: str, offset: Vec, rotation: Vec) -> None:
        """Collision boxes/spheres of a link; a link without any (pelvis) gets its visual boxes."""
        link, suffix, cls = self.links[part], "col", {}
        prims = [p for p in link.get("collision_primitives", []) if p["type"] in ("box", "sphere")]
        if not prims:
            prims = [p for p in link.get("visual_primitives", []) if p["type"] == "box"]
            suffix, cls = "vis", {"class": "visual"}
        for k, prim in enumerate(prims):
            box = prim["type"] == "box"
            size = np.abs(rotation) @ np.array(prim["size"]) / 2 if box else [prim["radius"]]
            pos = fmt(*(offset + rotation @ np.array(prim["xyz"])))
            ET.SubElement(
                el, "geom", cls, name=f"{part}_{suffix}{k}", type=prim["type"], size=fmt(*size), pos=pos
            )

    def hinge(self, el: ET.Element, name: str, webots: Json, axis: list[float] | None = None) -> None:
        lo, hi, effort = webots["limit_lower"], webots["limit_upper"], webots["max_effort"]
        # actuatorfrcrange: MuJoCo joint torque limit, read by Pinocchio as effortLimit.
        el.insert(0, ET.Element("joint", name=name, axis=fmt(*(axis or webots["axis"])), range=fmt(lo, hi),
                                actuatorfrcrange=fmt(-effort, effort)))  # fmt: skip
        self.joint_order.append(name)
        self.limits[name] = (lo, hi, effort)

    def leg(self, pelvis: ET.Element, s: str) -> None:
        parent = pelvis
        for num, function in LEG:
            j = self.joints[f"{s}leg_joint_{num}"]
            parts = [(j["child"], np.zeros(3), np.eye(3))]
            if function == "ankle_roll":  # weld the sole touch plate into the foot
                sole = self.fixed[f"{s}_sole_touch"]
                parts.append((sole["child"], np.array(sole["origin_xyz"]), rpy_matrix(sole["origin_rpy"])))
            parent = self.body(parent, j["child"], j["origin_xyz"], parts)
            self.hinge(parent, f"{s}_{function}", j)
            if site := {"hip_roll": "hip", "knee": "knee", "ankle_roll": "ankle"}.get(function):
                ET.SubElement(parent, "site", name=f"{s}_{site}_site")
        self.sole(parent, s)

    def sole_box(self, s: str) -> tuple[Vec, Vec]:
        """Centre and half-sizes of the sole touch plate's collision box, in foot axes."""
        sole = self.fixed[f"{s}_sole_touch"]
        size = np.array(self.links[sole["child"]]["collision_primitives"][0]["size"])
        return np.array(sole["origin_xyz"]), np.abs(rpy_matrix(sole["origin_rpy"])) @ size / 2

    def sole(self, foot: ET.Element, s: str) -> None:
        """Rename the welded touch-plate box to the sole geom; add sole and touch sites."""
        geom = foot.find(f"geom[@name='{s}_sole_touch_col0']")
        assert geom is not None
        geom.set("name", f"{s}_sole_geom")
        geom.set("class", "sole")
        centre, half = self.sole_box(s)
        ET.SubElement(foot, "site", name=f"{s}_sole", pos=fmt(centre[0], centre[1], centre[2] - half[2]))
        # 1 mm margin: box-plane contact points lie on the box edges and must fall inside the site.
        touch = fmt(*(half + 0.001))
        ET.SubElement(foot, "site", name=f"{s}_sole_touch_site", type="box", pos=fmt(*centre), size=touch)

    def arm(self, torso: ET.Element, s: str) -> None:
        parent = torso
        for num, function in ARM:
            j = self.joints[f"{s}arm_joint_{num}"]
            parts = [(j["child"], np.zeros(3), np.eye(3))]
            if function == "elbow":  # weld the hand into the forearm
                hand = self.joints[f"{s}arm_joint_5"]
                parts.append((hand["child"], np.array(hand["origin_xyz"]), np.eye(3)))
            parent = self.body(parent, j["child"], j["origin_xyz"], parts)
            self.hinge(parent, f"{s}_{function}", j)
            if function == "shoulder_yaw":
                ET.SubElement(parent, "site", name=f"{s}_shoulder_site")
        ET.SubElement(parent, "site", name=f"{s}_elbow_site")
        ET.SubElement(
            parent, "site", name=f"{s}_hand", pos=fmt(*self.joints[f"{s}arm_joint_5"]["origin_xyz"])
        )

    def head(self, torso: ET.Element) -> None:
        """Neck and head welded into one jointless body at the (removed) neck-pitch joint."""
        yaw, pitch = self.joints["head_joint_1"], self.joints["head_joint_2"]
        pos = np.array(yaw["origin_xyz"]) + np.array(pitch["origin_xyz"])
        parts = [("head", np.zeros(3), np.eye(3)), ("neck", -np.array(pitch["origin_xyz"]), np.eye(3))]
        el = self.body(torso, "head", list(pos), parts)
        sphere = self.links["head"]["collision_primitives"][0]
        ET.SubElement(el, "site", name="head_site", pos=fmt(*sphere["xyz"]))

    def sole_height(self, s: str, q: dict[str, float]) -> float:
        """FK: z of the sole bottom centre in the pelvis frame for leg joint angles q."""
        p, r = np.zeros(3), np.eye(3)
        for num, function in LEG:
            j = self.joints[f"{s}leg_joint_{num}"]
            p = p + r @ np.array(j["origin_xyz"])
            r = r @ rot(np.array(j["axis"], dtype=float), q.get(function, 0.0))
        assert np.allclose(r, np.eye(3), atol=1e-9), "stand pose must keep the foot flat"
        centre, half = self.sole_box(s)
        return float(p[2] + centre[2] - half[2])


def build(data: Json) -> ET.Element:
    b = Builder(data)
    root = ET.Element("mujoco", model="hoap2")
    commit = data["primary_source"]["commit"]
    note = f"generate.py from hoap2_parameters.json (numbers of Webots Hoap2.proto @ {commit})"
    root.append(ET.Comment(f" Generated by models/hoap2/{note}. See SOURCES.md. "))
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    ET.SubElement(root, "option", timestep="0.001", integrator="implicitfast")
    # A named class (childclass of the pelvis) so that the defaults do not leak into scene.xml.
    default = ET.SubElement(ET.SubElement(root, "default"), "default", {"class": "hoap2"})
    ET.SubElement(default, "joint", armature=fmt(ARMATURE), damping=fmt(DAMPING))
    ET.SubElement(default, "position", kp=fmt(KP), kv=fmt(KV))
    ET.SubElement(default, "geom", CONTACT | {"rgba": "0.65 0.65 0.7 1"})
    ET.SubElement(default, "site", size="0.005", rgba="1 0.3 0.3 0.5", group="4")
    ET.SubElement(ET.SubElement(default, "default", {"class": "sole"}), "geom", rgba="0.1 0.1 0.1 1")
    visual = {"contype": "0", "conaffinity": "0", "group": "1", "rgba": "0.5 0.5 0.55 1"}
    ET.SubElement(ET.SubElement(default, "default", {"class": "visual"}), "geom", visual)

    world = ET.SubElement(root, "worldbody")
    stand_z = -b.sole_height("l", STAND)
    assert abs(stand_z + b.sole_height("r", STAND)) < 1e-12
    # qpos0 (body pos) stands on the floor with straight legs; Pinocchio ignores a free-joint body's pos.
    zero_z = -b.sole_height("l", {})
    pelvis = b.body(world, "pelvis", [0.0, 0.0, zero_z], [("pelvis", np.zeros(3), np.eye(3))])
    pelvis.set("childclass", "hoap2")
    pelvis.insert(0, ET.Element("freejoint", name="root"))
    ET.SubElement(pelvis, "site", name="pelvis_site")
    hips = [np.array(b.joints[f"{s}leg_joint_1"]["origin_xyz"]) for s in "lr"]
    ET.SubElement(pelvis, "site", name="hips_mid_site", pos=fmt(*(hips[0] + hips[1]) / 2))
    b.leg(pelvis, "l")
    b.leg(pelvis, "r")
    torso = b.body(pelvis, "torso", [0.0, 0.0, 0.0], [("torso", np.zeros(3), np.eye(3))])
    # Webots turns the pelvis by q about -y in the torso frame; the torso turns by q about +y in the pelvis.
    b.hinge(torso, "waist_pitch", b.joints["body_joint_1"], axis=[0.0, 1.0, 0.0])
    shoulders = [np.array(b.joints[f"{s}arm_joint_1"]["origin_xyz"]) for s in "lr"]
    ET.SubElement(torso, "site", name="chest_site", pos=fmt(*(shoulders[0] + shoulders[1]) / 2))
    b.arm(torso, "l")
    b.arm(torso, "r")
    b.head(torso)

    actuator = ET.SubElement(root, "actuator")
    for name in b.joint_order:
        lo, hi, effort = b.limits[name]
        ET.SubElement(actuator, "position", {"class": "hoap2"}, name=name, joint=name,
                      ctrlrange=fmt(lo, hi), forcerange=fmt(-effort, effort))  # fmt: skip
    sensor = ET.SubElement(root, "sensor")
    for s in "lr":
        ET.SubElement(sensor, "touch", name=f"{s}_sole_touch", site=f"{s}_sole_touch_site")

    q = [next((v for k, v in STAND.items() if name.endswith(k)), 0.0) for name in b.joint_order]
    keyframe = ET.SubElement(root, "keyframe")
    ET.SubElement(keyframe, "key", name="stand", qpos=fmt(0, 0, stand_z, 1, 0, 0, 0, *q), ctrl=fmt(*q))
    total = data["summary"]["total_mass_kg"]
    print(f"stand: pelvis height {stand_z:.6f} m; total mass {b.total_mass:.6f} kg (JSON: {total})")
    return root


class UsageError(Exception):
    """Bad input to the script: one line for stderr, exit code 2."""


def read_parameters(path: Path | None) -> Json:
    """The parameter JSON at ``path`` (None: :data:`DEFAULT_JSON`); UsageError naming the file and the fix."""
    if path is None:
        if not DEFAULT_JSON.is_file():
            raise UsageError(f"no {DEFAULT_JSON.name} in {HERE} (it is not committed); pass the path of your copy: "
                             f"python {sys.argv[0]} PATH/TO/hoap2_parameters.json (the reference copy is "
                             "reference/hoap2/hoap2_parameters.json in the shared folder)")
        path = DEFAULT_JSON
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}; pass the path of hoap2_parameters.json") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UsageError(f"{path} is not JSON ({exc}); pass the path of hoap2_parameters.json") from None
    missing = sorted(REQUIRED_KEYS - data.keys()) if isinstance(data, dict) else sorted(REQUIRED_KEYS)
    if missing:
        raise UsageError(f"{path} is not a HOAP-2 parameter file (it lacks {', '.join(missing)}); pass the path of "
                         "hoap2_parameters.json")
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="?", type=Path, default=None,
                        help=f"hoap2_parameters.json (default: {DEFAULT_JSON.name} beside this script, if there)")
    parser.add_argument("-o", "--output", type=Path, default=HERE / "hoap2.xml")
    args = parser.parse_args()
    try:
        data = read_parameters(args.json)
    except UsageError as exc:
        print(f"generate.py: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    root = build(data)
    ET.indent(root, space="  ")
    args.output.write_text(ET.tostring(root, encoding="unicode") + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
