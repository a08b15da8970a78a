"""MuJoCo simulation of a robot under its position servos: state, CoM, sole contacts, ZMP, support.

One :class:`Simulation` owns an ``MjData``; the actuators are mapped to the robot's joints by name, so
``step(targets)`` takes joint targets in the robot's joint order.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.control.support import convex_hull, signed_distance, sole_corners
from pipeline.control.zmp import zmp_from_contact_forces
from pipeline.errors import RobotError
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class ContactState:
    """Contacts of one instant: which soles touch, ZMP, support polygon, and falls."""

    left: bool
    right: bool
    zmp: Vec  # (2,) [m], NaN without sole contact
    support: Vec  # (H, 2) [m] CCW support polygon of the soles in contact
    margin: float  # [m] signed distance of the ZMP inside the support polygon
    other_ground_contact: bool  # a robot geom other than a sole touches the ground


class Simulation:
    """The robot in its MuJoCo scene, driven by joint position targets."""

    def __init__(self, robot: Robot, timestep: float | None = None) -> None:
        self.robot = robot
        self.model = robot.mj_model
        if timestep is not None and not timestep > 0:
            raise RobotError(f"simulation timestep must be > 0 s, got {timestep}")
        if timestep is not None and timestep != self.model.opt.timestep:  # the scene's own step: shared, not copied
            self.model = copy.copy(robot.mj_model)  # the same compiled scene, without parsing it again
            self.model.opt.timestep = timestep
        self.data = mujoco.MjData(self.model)
        self._scratch: mujoco.MjData | None = None
        m = self.model
        self._actuator_of_joint = np.full(robot.n, -1, dtype=int)
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                joint = m.joint(int(m.actuator_trnid[a, 0])).name
                if joint in robot.joint_names:
                    self._actuator_of_joint[robot.joint_names.index(joint)] = a
        missing = [robot.joint_names[i] for i in np.flatnonzero(self._actuator_of_joint < 0)]
        if missing:
            raise RobotError(f"{robot.description.scene}: no actuator drives joints {missing}")
        feet = robot.description.feet
        self._sole_geoms = (self._geom_id(feet.left_sole_geom), self._geom_id(feet.right_sole_geom))
        self._sole_sites = (self._site_id(feet.left_sole_site), self._site_id(feet.right_sole_site))
        self._base_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.description.base_body)
        self._robot_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] != 0}
        self._force6 = np.zeros(6)
        self._hull_key: tuple[tuple[int, ...], bytes] | None = None
        self._hull: Vec = np.zeros((0, 2))

    def _geom_id(self, name: str) -> int:
        gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid < 0:
            raise RobotError(f"{self.robot.description.scene}: no geom {name!r} (named in robot.toml [feet])")
        return int(gid)

    def _site_id(self, name: str) -> int:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            raise RobotError(f"{self.robot.description.scene}: no site {name!r} (named in robot.toml [feet])")
        return int(sid)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: ArrayLike, targets: ArrayLike | None = None) -> None:
        """Set the configuration (Pinocchio q), zero velocity, servo targets (default: q's joints)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.robot.mj_qpos(q)
        self.set_targets(self.robot.split_q(q)[2] if targets is None else targets)
        mujoco.mj_forward(self.model, self.data)

    def set_targets(self, targets: ArrayLike) -> None:
        self.data.ctrl[self._actuator_of_joint] = np.asarray(targets, dtype=float)

    def controls(self, targets: ArrayLike) -> Vec:
        """The ``data.ctrl`` rows (K, nu) that :meth:`set_targets` would write for joint targets (K, n) (the other
        actuators keep their current control), for stepping with ``mj_step`` without a call per step here."""
        rows = np.asarray(targets, dtype=float).reshape(-1, self.robot.n)
        ctrl = np.tile(np.asarray(self.data.ctrl, dtype=float), (len(rows), 1))
        ctrl[:, self._actuator_of_joint] = rows
        return ctrl

    def step(self, targets: ArrayLike | None = None, n: int = 1) -> None:
        if targets is not None:
            self.set_targets(targets)
        mujoco.mj_step(self.model, self.data, nstep=n)

    def sync(self) -> None:
        """Recompute positions, CoM and contact forces for the current state (``mj_step`` leaves them one
        step behind ``qpos``); call before reading the state to log it."""
        mujoco.mj_forward(self.model, self.data)

    @contextmanager
    def synced_copy(self) -> Iterator[Simulation]:
        """``with sim.synced_copy(): ...`` reads the current state through this object's methods from a synced
        copy of the data (as after :meth:`sync`), leaving the live data exactly as :meth:`step` left it, for
        logging from a loop whose decisions read the live data."""
        live = self.data
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        mujoco.mj_copyData(self._scratch, self.model, live)
        self.data = self._scratch
        try:
            self.sync()
            yield self
        finally:
            self.data = live

    def q(self) -> Vec:
        return self.robot.q_from_mj(self.data.qpos)

    def joint_pos(self) -> Vec:
        return np.array(self.data.qpos[7:])

    def com(self) -> Vec:
        """Whole-robot CoM [m], world (the subtree of the floating base)."""
        return np.array(self.data.subtree_com[self._base_body])

    def touching(self) -> tuple[bool, bool, bool]:
        """(left sole, right sole, another robot geom) touching the environment now; the cheap part of
        :meth:`contact_state` (no forces, no support polygon)."""
        d = self.data
        touching = [False, False]
        other = False
        for g1, g2 in zip(d.contact.geom1.tolist(), d.contact.geom2.tolist(), strict=True):
            robot_g = g1 if g1 in self._robot_geoms else g2
            env_g = g2 if robot_g == g1 else g1
            if env_g in self._robot_geoms:
                continue
            if robot_g in self._sole_geoms:
                touching[self._sole_geoms.index(robot_g)] = True
            else:
                other = True
        return touching[0], touching[1], other

    def _sole_forces(self) -> tuple[list[bool], bool, Vec, Vec]:
        """(which soles touch, whether another robot geom touches the environment, the soles' contact points
        (N, 3) and the world forces on the robot there (N, 3)) from the active contacts."""
        m, d = self.model, self.data
        points: list[Vec] = []
        forces: list[Vec] = []
        touching = [False, False]
        other = False
        contact = d.contact
        frames, positions = contact.frame, contact.pos
        for i, (g1, g2) in enumerate(zip(contact.geom1.tolist(), contact.geom2.tolist(), strict=True)):
            robot_g = g1 if g1 in self._robot_geoms else g2
            env_g = g2 if robot_g == g1 else g1
            if env_g in self._robot_geoms:
                continue  # self-contact
            if robot_g not in self._sole_geoms:
                other = True
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            # force in the contact frame acts on geom2 from geom1; frame rows are the axes (world)
            f_world = frames[i].reshape(3, 3).T @ self._force6[:3]
            touching[self._sole_geoms.index(robot_g)] = True
            points.append(positions[i].copy())
            forces.append(-f_world if robot_g == g1 else f_world)
        return touching, other, np.array(points).reshape(-1, 3), np.array(forces).reshape(-1, 3)

    def zmp(self) -> Vec:
        """The ZMP (2,) [m] of :meth:`contact_state` alone (NaN without sole contact), without the support polygon."""
        _, _, points, forces = self._sole_forces()
        return zmp_from_contact_forces(points, forces)

    def contact_state(self) -> ContactState:
        touching, other, points, forces = self._sole_forces()
        zmp = zmp_from_contact_forces(points, forces)
        hull = self._support_polygon(touching)
        return ContactState(left=touching[0], right=touching[1], zmp=zmp, support=hull,
                            margin=signed_distance(zmp, hull), other_ground_contact=other)

    def _support_polygon(self, touching: list[bool]) -> Vec:
        """:func:`convex_hull` of the touching soles' corners, recomputed only when the contact set or a corner
        changes (a held pose, or soles at rest, reuse the last one)."""
        sides = tuple(side for side in (0, 1) if touching[side])
        if not sides:
            return np.zeros((0, 2))
        points = np.concatenate([self.sole_corners(side) for side in sides])[:, :2]
        key = (sides, points.tobytes())
        if self._hull_key != key:
            self._hull_key, self._hull = key, convex_hull(points)
        return self._hull.copy()

    def servo_gains(self) -> tuple[Vec, Vec]:
        """Stiffness k_p [N·m/rad] and damping k_v [N·m·s/rad] (n,) of each joint's position servo
        (``τ = k_p (u − q) − k_v q̇``)."""
        a = self._actuator_of_joint
        return np.array(self.model.actuator_gainprm[a, 0]), np.array(-self.model.actuator_biasprm[a, 2])

    def sole_positions(self) -> Vec:
        """World positions (2, 3) of the left and right sole sites."""
        return np.array([self.data.site_xpos[s] for s in self._sole_sites])

    def sole_corners(self, side: int) -> Vec:
        """World corners (4, 3) of the left (0) or right (1) sole rectangle."""
        sid = self._sole_sites[side]
        return sole_corners(self.data.site_xpos[sid], self.data.site_xmat[sid].reshape(3, 3),
                            self.robot.description.feet.sole_size)
