"""The planned squat played under the position servos, its targets offset by the servos' static deflection.

A position servo only makes torque by being deflected (``τ = k_p (u − q)`` at rest), so played as targets the
planned angles sag under the robot's weight by ``τ / k_p``: little on a light robot, enough on a heavy one to
put its CoM behind its soles at the bottom of a squat. With ``compliance`` each target is the planned angle plus
the static torque that holds the planned configuration on both soles (the least-norm split of
:class:`pipeline.control.servo_compensation.StaticTorques`) over the servo stiffness read from the simulation,
clipped to the joint limits; the planned angles are recorded as what the servos should reach (``desired``).
"""

from __future__ import annotations

import numpy as np

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.control.servo_compensation import StaticTorques, servo_offsets
from pipeline.robot.limits import check_joint_limits
from pipeline.robot.model import Robot
from pipeline.robot.playback import PlaybackConfig, play
from pipeline.robot.simulation import Simulation


def play_squat(robot: Robot, plan: RobotTrajectory, config: PlaybackConfig, compliance: bool, *,
               show_progress: bool = False) -> Rollout:
    """Play ``plan`` (the planned angles at its rate, the squat stands on both soles) in MuJoCo from its first
    frame (module docstring); raises InputError when a planned frame is outside the joint limits."""
    check_joint_limits(plan.joint_pos, robot)
    sim = Simulation(robot, config.timestep)
    desired = np.asarray(plan.joint_pos, dtype=float)
    qs = [robot.q(p, o, j) for p, o, j in zip(plan.base_pos, plan.base_quat, desired, strict=True)]
    targets = desired
    if compliance:
        torques, kp = StaticTorques(robot), sim.servo_gains()[0]
        offsets = np.array([servo_offsets(torques(q, (True, True)), kp) for q in qs])
        targets = np.clip(desired + offsets, robot.lower, robot.upper)
    times = np.arange(plan.n_frames) / plan.rate
    return play(sim, qs[0], times, targets, config, desired=desired if compliance else None,
                show_progress=show_progress)
