"""The 5-link planar biped (dissertation ch. 3.4) as MJCF, and a small accessor for its indices and figures.

PD gains: ch. 3.5.2 prints K_p^hip = 4.0 N·m/deg, K_d^hip = 0.07 N·m·s/deg, K_p^knee = 8.0 N·m/deg,
K_d^knee = 0.09 N·m·s/deg. Per degree these are 229 N·m/rad on a 2 kg robot whose hips are direct-drive
motors (≈70 N·m at 0.3 rad of error), at odds with the "low PD gains" and the large hip phase lag the text
reports; we read the figures per radian (hip: ω ≈ 26 rad/s, ζ ≈ 0.2 on a free thigh). :data:`GAINS_PER_RAD`
records the choice; :func:`set_gains` changes them.

Rounded soles. Ch. 3.4 says only "rounded soles with no ankles"; the radius is not given. Each sole is a sphere of
:data:`SOLE_RADIUS` = 2 cm whose bottom is 0.2 m below the knee. (A 0.1 m arc was tried while debugging: one seed
did not succeed within 1000 trials where the 2 cm sole did at 571; ``load_model(sole_radius=...)`` keeps it open.)

Boom (interpretation). The real robot walks on a tether boom (Fig. 3.2) that keeps it in the sagittal plane; we
model it by the three planar root joints (x and z slides, pitch hinge). A boom also moves with the robot: its mass
adds inertia to the robot's horizontal and vertical motion (and, counterweighted, no weight). The dissertation gives
no figure; :data:`BOOM_MASS` = 3 kg of effective mass is added as armature of the two slides (inertia without
weight, the body pitch left free). It slows the forward fall of the 0.4 m robot between steps; in our debugging
runs (several settings changing at once, so not a clean ablation) no run without it learned to walk, and the first
seed with it and the final settings succeeded in 571 trials.
Both choices are load_model() arguments (``sole_radius``, ``boom_mass``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from pipeline.resources import bundled

GAINS_PER_RAD = True
JOINTS = ("boom_x", "boom_z", "pitch", "hip_l", "knee_l", "hip_r", "knee_r")
ACTUATORS = ("hip_l", "knee_l", "hip_r", "knee_r")
LINK_LENGTH = 0.2
"""[m] thigh and shank, hip axis to knee axis and knee axis to the bottom of the sole."""


def model_path() -> Path:
    """The packaged MJCF file (package data of synergy_cpg_biped, found like Synergy's own bundled files)."""
    return bundled("synergy_cpg_biped", "biped.xml")


SOLE_RADIUS = 0.02
"""[m] radius of the rounded soles in the MJCF (the dissertation does not give it; see the module docstring)."""


BOOM_MASS = 3.0
"""[kg] effective mass of the boom at the robot, added to the horizontal and vertical root slides (see module doc)."""


def load_model(extra_shank_mass: float = 0.0, side: str = "r", sole_radius: float | None = None,
               boom_mass: float | None = None, slope_deg: float = 0.0,
               seesaw: tuple[float, float, float] | None = None) -> mujoco.MjModel:
    """The biped's MjModel; ``extra_shank_mass`` [kg] is added at the middle of one shank (ch. 3.6.3: 0.15 kg).

    ``sole_radius`` [m] rebuilds the soles (and foot switches) with another radius, the sole's bottom kept at
    0.2 m below the knee. ``boom_mass`` [kg] (default :data:`BOOM_MASS`) is inertia without weight on the two root
    slides. ``slope_deg`` tilts gravity: the robot walks up a slope of that angle (negative: down).
    ``seesaw = (x, length, height)`` [m] adds a seesaw-like metal sheet (ch. 3.6.3, Fig. 3.9): a 2 mm plank of
    0.3 kg, ``length`` long, pivoting about its middle at ``x`` on a ridge ``height`` high, free to tip until an end
    touches the floor (slope ±asin(height / (length/2))).
    """
    xml = model_path().read_text()
    if seesaw is not None:
        x, length, height = (float(v) for v in seesaw)
        tilt = math.asin(min(0.99, height / (0.5 * length)))
        plank = (f'<body name="seesaw" pos="{x:.6g} 0 {height:.6g}"><joint name="seesaw" type="hinge" axis="0 1 0" '
                 f'range="{-tilt:.6g} {tilt:.6g}" damping="0.01"/><geom name="seesaw" type="box" '
                 f'size="{0.5 * length:.6g} 0.15 0.001" mass="0.3" contype="0" conaffinity="1" '
                 f'rgba="0.7 0.7 0.75 1"/></body>')
        xml = xml.replace("</worldbody>", plank + "</worldbody>")
    if sole_radius is not None and sole_radius != SOLE_RADIUS:
        r, c = float(sole_radius), f"{-(LINK_LENGTH - float(sole_radius)):.6g}"
        xml = re.sub(r'(name="sole_[lr]"[^>]*?)pos="[^"]*" size="[^"]*"', rf'\1pos="0 0 {c}" size="{r:.6g}"', xml)
        xml = re.sub(r'(name="switch_[lr]"[^>]*?)pos="[^"]*" size="[^"]*"',
                     rf'\1pos="0 0 {c}" size="{r + 0.002:.6g}"', xml)
    model = mujoco.MjModel.from_xml_string(xml)
    boom = BOOM_MASS if boom_mass is None else float(boom_mass)
    model.dof_armature[0] += boom
    model.dof_armature[1] += boom
    if slope_deg:
        a = math.radians(slope_deg)
        model.opt.gravity[:] = [-9.81 * math.sin(a), 0.0, -9.81 * math.cos(a)]
    if extra_shank_mass:
        add_point_mass(model, f"shank_{side}", extra_shank_mass, np.array([0.0, 0.0, -0.1]))
    return model


def add_point_mass(model: mujoco.MjModel, body: str, mass: float, pos: np.ndarray) -> None:
    """Add a point mass at ``pos`` (body frame) to ``body``: new mass, CoM and inertia (parallel axis)."""
    b = model.body(body)
    m0, c0 = float(b.mass[0]), b.ipos.copy()
    m1 = m0 + mass
    c1 = (m0 * c0 + mass * pos) / m1

    def shift(m: float, c: np.ndarray) -> np.ndarray:
        d = c - c1
        return m * (float(d @ d) * np.eye(3) - np.outer(d, d))

    # body inertia is diagonal in its inertial frame; the capsule/sphere frames are aligned with the body here
    inertia = np.diag(b.inertia.copy()) + shift(m0, c0) + shift(mass, pos)
    b.mass[0] = m1
    b.ipos[:] = c1
    b.inertia[:] = np.diag(inertia)
    b.iquat[:] = [1.0, 0.0, 0.0, 0.0]


def set_gains(model: mujoco.MjModel, kp_hip: float, kd_hip: float, kp_knee: float, kd_knee: float) -> None:
    """Set the position-servo PD gains (eq. 3.17–3.18) in N·m/rad and N·m·s/rad."""
    for name, kp, kd in (("hip_l", kp_hip, kd_hip), ("hip_r", kp_hip, kd_hip),
                         ("knee_l", kp_knee, kd_knee), ("knee_r", kp_knee, kd_knee)):
        a = model.actuator(name)
        a.gainprm[0] = kp
        a.biasprm[1] = -kp
        a.biasprm[2] = -kd


@dataclass(frozen=True)
class BipedFigures:
    """The model's masses [kg] and lengths [m], read back from the compiled model."""

    total_mass: float
    body_mass: float
    thigh_mass: float
    shank_mass: float
    thigh_length: float
    shank_length: float
    sole_radius: float
    hip_height: float


def figures(model: mujoco.MjModel) -> BipedFigures:
    """Masses and lengths of the compiled model (for tests and the report)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    hip = data.xpos[model.body("thigh_l").id]
    knee = data.xpos[model.body("shank_l").id]
    sole = model.geom("sole_l")
    sole_c = data.geom_xpos[sole.id]
    radius = float(sole.size[0])
    return BipedFigures(
        total_mass=float(np.sum(model.body_mass)),
        body_mass=float(model.body("body").mass[0]),
        thigh_mass=float(model.body("thigh_l").mass[0]),
        shank_mass=float(model.body("shank_l").mass[0]),
        thigh_length=float(np.linalg.norm(hip - knee)),
        shank_length=float(knee[2] - (sole_c[2] - radius)),
        sole_radius=radius,
        hip_height=float(hip[2] - (sole_c[2] - radius)),
    )
