"""A robot: Pinocchio kinematics (frames, CoM, Jacobians, limits) and the matching MuJoCo model.

Configurations ``q`` follow Pinocchio: ``[base position (3), base quaternion (x, y, z, w), joints]``;
velocities ``v`` are ``[base linear (3, local), base angular (3, local), joint rates]``. Artifacts
store quaternions as (w, x, y, z), as MuJoCo does; :meth:`Robot.q` and :meth:`Robot.split_q` convert.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import RobotError
from pipeline.robot.description import RobotDescription, load_description

Vec = NDArray[np.float64]


class Robot:
    """Kinematics of one robot description, with its MuJoCo model on demand."""

    def __init__(self, description: RobotDescription) -> None:
        self.description = description
        self.name = description.name
        self.model: Any = pin.buildModelFromMJCF(str(description.mjcf))
        self.data: Any = self.model.createData()
        names = list(self.model.names)
        if len(names) < 2 or names[1] != description.base_joint or self.model.joints[1].nq != 7:
            raise RobotError(f"{description.mjcf}: the first joint must be the free joint "
                             f"{description.base_joint!r} of {description.base_body!r}; found {names[1:2]}",
                             path=str(description.mjcf))
        self.joint_names: tuple[str, ...] = tuple(names[2:])
        for j in self.model.joints[2:]:
            if j.nq != 1:
                raise RobotError(f"{description.mjcf}: only hinge/slide joints are supported besides the "
                                 "free base joint", path=str(description.mjcf))
        self.n = len(self.joint_names)
        self.nq: int = self.model.nq
        self.nv: int = self.model.nv
        self.lower: Vec = np.array(self.model.lowerPositionLimit[7:], dtype=float)
        self.upper: Vec = np.array(self.model.upperPositionLimit[7:], dtype=float)
        self.mass = float(pin.computeTotalMass(self.model))
        self._base_frame = self.frame_id(description.base_body)
        self._check_groups_and_frames()
        self.velocity_limits: Vec = self._per_joint("velocity_per_joint", description.velocity_limit,
                                                    description.velocity_per_joint)
        """(n,) [rad/s] each joint's velocity limit: ``[limits.velocity_per_joint]``, else ``[limits] velocity``."""
        self.effort_limits: Vec = self._per_joint("effort_per_joint", description.effort_limit,
                                                  description.effort_per_joint)
        """(n,) [N m] each joint's torque limit: ``[limits.effort_per_joint]``, else ``[limits] effort``."""

    def _per_joint(self, key: str, default: float, table: Mapping[str, float]) -> Vec:
        """(n,) the scalar ``default`` with the joints of ``table`` replaced (a joint not in the MJCF: RobotError
        naming robot.toml and ``[limits.<key>]``)."""
        unknown = [j for j in table if j not in self.joint_names]
        if unknown:
            toml = self.description.toml
            raise RobotError(f"{toml}: [limits.{key}] names {unknown}, not joints of {self.description.mjcf.name}; "
                             f"its joints are {', '.join(self.joint_names)}", path=str(toml), key=f"limits.{key}")
        return np.array([float(table.get(j, default)) for j in self.joint_names], dtype=float)

    def _check_groups_and_frames(self) -> None:
        """Every ``[groups]`` joint and every ``[frames]`` site exists in the MJCF (else a RobotError naming
        robot.toml, the key and the fix)."""
        toml = self.description.toml
        for group, joints in self.description.groups.items():
            unknown = [j for j in joints if j not in self.joint_names]
            if unknown:
                raise RobotError(f"{toml}: [groups] {group} names {unknown}, not joints of "
                                 f"{self.description.mjcf.name}; its joints are {', '.join(self.joint_names)}",
                                 path=str(toml), key=f"groups.{group}")
        for keypoint, site in self.description.frames.items():
            if not self.model.existFrame(site):
                raise RobotError(f"{toml}: [frames] {keypoint} = {site!r} is no site or body of "
                                 f"{self.description.mjcf.name}; name one of its sites", path=str(toml),
                                 key=f"frames.{keypoint}")

    # -- configurations -----------------------------------------------------------------------------
    def q(self, base_pos: ArrayLike, base_quat_wxyz: ArrayLike, joint_pos: ArrayLike) -> Vec:
        w, x, y, z = np.asarray(base_quat_wxyz, dtype=float)
        joints = np.asarray(joint_pos, dtype=float)
        if joints.shape != (self.n,):
            raise RobotError(f"{self.name}: expected {self.n} joint angles, got shape {joints.shape}")
        return np.concatenate([np.asarray(base_pos, dtype=float), [x, y, z, w], joints])

    def split_q(self, q: ArrayLike) -> tuple[Vec, Vec, Vec]:
        q = np.asarray(q, dtype=float)
        x, y, z, w = q[3:7]
        return q[:3].copy(), np.array([w, x, y, z]), q[7:].copy()

    def joint_vector(self, angles: dict[str, float] | Any) -> Vec:
        """Joint angles in model order from a name -> angle mapping (unnamed joints are 0)."""
        unknown = sorted(set(angles) - set(self.joint_names))
        if unknown:
            raise RobotError(f"{self.name}: unknown joints {unknown}; joints are {', '.join(self.joint_names)}")
        return np.array([float(angles.get(n, 0.0)) for n in self.joint_names])

    def pose_q(self, pose: str) -> Vec:
        poses = self.description.poses
        if pose not in poses:
            raise RobotError(f"{self.name}: unknown pose {pose!r}; poses in robot.toml: "
                             f"{', '.join(sorted(poses)) or '(none)'}", pose=pose)
        p = poses[pose]
        return self.q(p.base_pos, p.base_quat, self.joint_vector(p.joints))

    def random_q(self, rng: np.random.Generator) -> Vec:
        """A random configuration: joints uniform within limits, base anywhere near the origin."""
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        return self.q(rng.uniform(-0.5, 0.5, 3) + np.array([0.0, 0.0, 0.3]), quat, rng.uniform(self.lower, self.upper))

    # -- kinematics ---------------------------------------------------------------------------------
    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            frames = sorted(f.name for f in self.model.frames)
            raise RobotError(f"{self.name}: no frame {name!r}; frames: {', '.join(frames)}", frame=name)
        return int(self.model.getFrameId(name))

    def joint_group(self, group: str) -> tuple[str, ...]:
        """The joints of robot.toml ``[groups]`` ``group``, in the robot's joint order."""
        groups = self.description.groups
        if group not in groups:
            raise RobotError(f"{self.description.toml}: no joint group {group!r} in [groups]; add {group} = [joint "
                             f"names] (groups: {', '.join(sorted(groups)) or '(none)'})", key=f"groups.{group}")
        members = set(groups[group])
        return tuple(j for j in self.joint_names if j in members)

    def joint_group_indices(self, group: str) -> tuple[int, ...]:
        """Indices into the joint vector (``q[7:]``) of :meth:`joint_group`, ascending."""
        members = set(self.joint_group(group))
        return tuple(i for i, j in enumerate(self.joint_names) if j in members)

    def keypoint_frame(self, keypoint: str) -> str:
        frames = self.description.frames
        if keypoint not in frames:
            raise RobotError(f"{self.name}: no keypoint {keypoint!r} in robot.toml [frames]; keypoints: "
                             f"{', '.join(sorted(frames))}", keypoint=keypoint)
        return frames[keypoint]

    def forward(self, q: ArrayLike) -> None:
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(self.model, self.data)

    def com(self, q: ArrayLike) -> Vec:
        """Centre of mass [m], world frame."""
        return np.array(pin.centerOfMass(self.model, self.data, np.asarray(q, dtype=float)))

    def com_jacobian(self, q: ArrayLike) -> Vec:
        """CoM Jacobian (3, nv): d com / d v."""
        return np.array(pin.jacobianCenterOfMass(self.model, self.data, np.asarray(q, dtype=float)))

    def frame_placement(self, name: str, q: ArrayLike) -> tuple[Vec, Vec]:
        """Position (3,) and rotation (3, 3) of a frame, world."""
        fid = self.frame_id(name)
        self.forward(q)
        placement = self.data.oMf[fid]
        return np.array(placement.translation), np.array(placement.rotation)

    def frame_jacobian(self, name: str, q: ArrayLike) -> Vec:
        """Frame Jacobian (6, nv), linear rows first, expressed in the world-aligned frame at the origin."""
        fid = self.frame_id(name)
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.array(pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED))

    def body_positions(self, q: ArrayLike, bodies: Sequence[str] | None = None) -> dict[str, Vec]:
        """World position of each body frame (MJCF bodies are Pinocchio BODY frames)."""
        self.forward(q)
        out = {}
        for f_id, frame in enumerate(self.model.frames):
            if frame.type == pin.FrameType.BODY and (bodies is None or frame.name in bodies):
                out[frame.name] = np.array(self.data.oMf[f_id].translation)
        return out

    def integrate(self, q: ArrayLike, v: ArrayLike) -> Vec:
        return np.array(pin.integrate(self.model, np.asarray(q, dtype=float), np.asarray(v, dtype=float)))

    # -- MuJoCo ---------------------------------------------------------------------------------------
    @functools.cached_property
    def mj_model(self) -> mujoco.MjModel:
        """The MuJoCo model of the simulation scene; its joint order is checked against Pinocchio's."""
        model = mujoco.MjModel.from_xml_path(str(self.description.scene))
        mj_joints = [model.joint(i).name for i in range(model.njnt)]
        if mj_joints[0] != self.description.base_joint or tuple(mj_joints[1:]) != self.joint_names:
            raise RobotError(f"{self.description.scene}: MuJoCo joint order {mj_joints} differs from "
                             f"Pinocchio's {[self.description.base_joint, *self.joint_names]}")
        return model

    def mj_qpos(self, q: ArrayLike) -> Vec:
        """MuJoCo qpos (base quaternion w, x, y, z) from a Pinocchio q."""
        base_pos, quat, joints = self.split_q(q)
        return np.concatenate([base_pos, quat, joints])

    def q_from_mj(self, qpos: ArrayLike) -> Vec:
        qpos = np.asarray(qpos, dtype=float)
        return self.q(qpos[:3], qpos[3:7], qpos[7:])


@functools.lru_cache(maxsize=8)
def _load_cached(path: Path) -> Robot:
    return Robot(load_description(path))


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a robot by name (a folder of ``models/``, e.g. ``kid``) or by a folder/``robot.toml`` path."""
    from pipeline.robot.description import find_robot

    return _load_cached(find_robot(name_or_path).resolve())
