"""Inverse kinematics: one solver (:func:`.solver.solve`) over task objects (:mod:`.tasks`) and constraints
(:mod:`.constraints`); the retargeting problem built from them is :class:`.frame_ik.FrameIK`."""

from pipeline.robot.ik.constraints import FloorPoints, JointBounds, VelocityBounds
from pipeline.robot.ik.frame_ik import FrameIK, FrameIKConfig, FrameTargets
from pipeline.robot.ik.solver import IKConfig, IKProblem, IKResult, box_solve, solve
from pipeline.robot.ik.tasks import (
    Com,
    Damping,
    FrameOrientation,
    FramePose,
    FramePosition,
    Kinematics,
    Posture,
    Smoothness,
    Task,
)

__all__ = ["Com", "Damping", "FloorPoints", "FrameIK", "FrameIKConfig", "FrameOrientation", "FramePose",
           "FramePosition", "FrameTargets", "IKConfig", "IKProblem", "IKResult", "JointBounds", "Kinematics", "Posture",
           "Smoothness", "Task", "VelocityBounds", "box_solve", "solve"]
