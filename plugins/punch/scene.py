"""The punch scene: the robot's MuJoCo scene plus a 0.1 kg ball (a free sphere) in front of the punching fist.

The ball's lengths (radius, gap) are stated for HOAP-2, as the punch's are
(:class:`~plugins.punch.options.BallConfig`); on another robot the scene takes :meth:`BallConfig.scaled` by
robot.toml ``[tasks.punch] length_scale`` (s): radius and gap × s, mass × s³ (a ball of the same density in a
scene scaled with the arm). When the robot's model keeps the fist geom
out of MuJoCo's contype/conaffinity collisions (a model with explicit contact pairs), an explicit pair of the fist
geom and the ball is added, so the fist hits the ball on every robot.

The ball is a free body with ``gravcomp = 1`` (it hangs still in the air, like a punching ball on a string
without the string) so that after the hit it flies straight on at the speed the punch gave it. Its contact
with the robot is MuJoCo's spring-damper soft contact, set by the ball geom's ``solref = (timeconst,
dampratio)`` (the ball's geom has the higher priority, so its solref is used for robot–ball contacts).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation
from plugins.punch.options import BallConfig
from plugins.punch.punch_arm import punch_arm

Vec = NDArray[np.float64]

def fist_front(robot: Robot, q: ArrayLike) -> Vec:
    """World position (3,) of the fist's most forward (+x) surface point at configuration ``q``, the fist being
    robot.toml [tasks.punch] ``fist_geom``: for a capsule the front of its forward end cap (the cap centre's height
    and side), for a sphere its front at its centre's height and side, for a box (and other geoms) the most forward
    corner of its bounding box at the geom centre's height and side."""
    model = robot.mj_model
    data = mujoco.MjData(model)
    data.qpos[:] = robot.mj_qpos(q)
    mujoco.mj_kinematics(model, data)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, punch_arm(robot).fist_geom)
    centre = np.array(data.geom_xpos[gid])
    rot = data.geom_xmat[gid].reshape(3, 3)
    kind, size = int(model.geom_type[gid]), model.geom_size[gid]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        front_x = centre[0] + size[0]
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # the segment ± half-length along the local z axis, radius around
        end = centre + np.sign(rot[0, 2]) * size[1] * rot[:, 2]  # the forward end cap's centre
        return np.array([end[0] + size[0], end[1], end[2]])
    else:
        centre_local, half = model.geom_aabb[gid, :3], model.geom_aabb[gid, 3:]
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        front_x = float(np.max((centre + (centre_local + signs * half) @ rot.T)[:, 0]))
    return np.array([front_x, centre[1], centre[2]])


def ball_position(robot: Robot, q: ArrayLike, ball: BallConfig) -> Vec:
    """Ball centre (3,): ``gap + radius`` ahead (+x) of the fist at ``q``, at the fist's height and side."""
    return fist_front(robot, q) + np.array([ball.gap + ball.radius, 0.0, 0.0])


def build_model(robot: Robot, timestep: float, ball_pos: ArrayLike, ball: BallConfig) -> mujoco.MjModel:
    """The robot's scene with the ball body appended last (robot ids unchanged), physics step ``timestep``."""
    spec = mujoco.MjSpec.from_file(str(robot.description.scene))
    spec.option.timestep = timestep
    for geom in spec.geoms:  # the ground: contype 2 keeps it from colliding with the ball (conaffinity 1)
        if geom.parent.name == "world":
            geom.contype = 2
    body = spec.worldbody.add_body(name="ball", pos=np.asarray(ball_pos, dtype=float), gravcomp=1.0)
    body.mass = ball.mass  # the robot's compiler takes inertias from <inertial>, not from geoms
    body.inertia = np.full(3, 0.4 * ball.mass * ball.radius**2)
    body.explicitinertial = True
    body.add_freejoint(name="ball_free")
    body.add_geom(name="ball_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[ball.radius, 0.0, 0.0],
                  mass=ball.mass, contype=0, conaffinity=1, priority=2, friction=[0.3, 0.005, 0.0001],
                  solref=[ball.timeconst, ball.dampratio], rgba=[0.9, 0.2, 0.1, 1.0])
    fist = punch_arm(robot).fist_geom
    model = robot.mj_model
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, fist)
    if not int(model.geom_contype[gid]) & 1:  # the ball's conaffinity: 1, its contype 0
        spec.add_pair(geomname1=fist, geomname2="ball_geom", condim=3, friction=[0.3, 0.3, 0.005, 0.0001, 0.0001],
                      solref=[ball.timeconst, ball.dampratio])
    return spec.compile()


class PunchSimulation(Simulation):
    """:class:`Simulation` of the punch scene: the robot's state is the first ``robot.nq`` of qpos, the ball's
    free joint follows. Sole contacts, ZMP and the CoM ignore the ball."""

    def __init__(self, robot: Robot, timestep: float, ball_pos: ArrayLike, ball: BallConfig) -> None:
        super().__init__(robot)
        self.model = build_model(robot, timestep, ball_pos, ball)
        self.data = mujoco.MjData(self.model)
        self.ball_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "ball")
        self.ball_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "ball_geom")
        # Simulation counts every geom outside the world body as the robot's, the ball's too: its contacts with
        # the robot are skipped like self-contacts, and it cannot touch the ground (contype/conaffinity above)
        self._robot_geoms = {g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] != 0}
        self._nq = robot.nq
        self._nv = robot.nv

    def reset(self, q: ArrayLike, targets: ArrayLike | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)  # the ball goes back to its body position (qpos0)
        self.data.qpos[: self._nq] = self.robot.mj_qpos(q)
        self.set_targets(self.robot.split_q(q)[2] if targets is None else targets)
        mujoco.mj_forward(self.model, self.data)

    def q(self) -> Vec:
        return self.robot.q_from_mj(self.data.qpos[: self._nq])

    def joint_pos(self) -> Vec:
        return np.array(self.data.qpos[7: self._nq])

    def ball_pos(self) -> Vec:
        return np.array(self.data.qpos[self._nq: self._nq + 3])

    def ball_vel(self) -> Vec:
        """World linear velocity (3,) of the ball [m/s]."""
        return np.array(self.data.qvel[self._nv: self._nv + 3])

    def ball_touched(self) -> bool:
        """True when the ball touches any robot geom now."""
        contact = self.data.contact
        return self.ball_geom in contact.geom1.tolist() or self.ball_geom in contact.geom2.tolist()
