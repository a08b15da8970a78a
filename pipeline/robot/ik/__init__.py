"""Inverse kinematics: one solver (:func:`.solver.solve`) over task objects (:mod:`.tasks`) and constraints
(:mod:`.constraints`); the retargeting problem built from them is :class:`.frame_ik.FrameIK`."""

from pipeline.robot.ik.constraints import AccelerationBounds, FloorPoints, JointBounds, VelocityBounds
from pipeline.robot.ik.frame_ik import FrameIK, FrameIKConfig, FrameTargets
from pipeline.robot.ik.solver import IKConfig, IKProblem, IKResult, box_solve, solve
from pipeline.robot.ik.tasks import (
    Acceleration,
    Com,
    Damping,
    FrameOrientation,
    FramePose,
    FramePosition,
    Kinematics,
    Posture,
    Smoothness,
    Task,
    predict,
)

__all__ = ["Acceleration", "AccelerationBounds", "Com", "Damping", "FloorPoints", "FrameIK", "FrameIKConfig",
           "FrameOrientation", "FramePose", "FramePosition", "FrameTargets", "IKConfig", "IKProblem", "IKResult",
           "JointBounds", "Kinematics", "Posture", "Smoothness", "Task", "VelocityBounds", "box_solve", "predict",
           "solve"]
