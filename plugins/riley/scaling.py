"""Limb-ratio scaling (Riley et al. 2003): human keypoints -> targets with the robot's segment lengths.

Each segment of the keypoint tree (pelvis -> hips -> knees -> ankles; pelvis -> chest -> shoulders ->
elbows -> hands; chest -> head) keeps the human's direction at every frame and is scaled by
robot length / human length (the human length is its median over the clip). The root (pelvis) moves
with the leg ratio. Targets are then shifted vertically so that, in stance, the ankles are at the
robot's ankle height above its soles.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pipeline.robot.model import Robot


TREE: tuple[tuple[str, str], ...] = (
    ("pelvis", "left_hip"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
    ("pelvis", "right_hip"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
    ("pelvis", "chest"), ("chest", "head"),
    ("chest", "left_shoulder"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_hand"),
    ("chest", "right_shoulder"), ("right_shoulder", "right_elbow"), ("right_elbow", "right_hand"),
)


def segment_key(parent: str, child: str) -> str:
    return f"{parent}->{child}"


def human_lengths(points: Mapping[str, np.ndarray], valid: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Median length [m] of every segment whose two keypoints exist."""
    out = {}
    for parent, child in TREE:
        if parent in points and child in points:
            both = valid[parent] & valid[child]
            if both.any():
                out[segment_key(parent, child)] = float(np.median(
                    np.linalg.norm(points[child][both] - points[parent][both], axis=-1)))
    return out


def robot_lengths(robot: Robot, q: np.ndarray) -> dict[str, float]:
    """Segment lengths [m] between the robot's keypoint frames at configuration ``q``."""
    pos = {kp: robot.frame_placement(robot.keypoint_frame(kp), q)[0] for kp in robot.description.frames}
    return {segment_key(p, c): float(np.linalg.norm(pos[c] - pos[p])) for p, c in TREE if p in pos and c in pos}


def scale_keypoints(points: Mapping[str, np.ndarray], human: Mapping[str, float], robot: Mapping[str, float],
                    ) -> tuple[dict[str, np.ndarray], dict[str, float], float]:
    """Scaled targets (name -> (T, 3)), the ratio of each segment, and the root (leg) ratio."""
    leg = [segment_key("left_hip", "left_knee"), segment_key("left_knee", "left_ankle"),
           segment_key("right_hip", "right_knee"), segment_key("right_knee", "right_ankle")]
    root_ratio = sum(robot[k] for k in leg) / sum(human[k] for k in leg)
    ratios = {k: robot[k] / human[k] for k in human if k in robot and human[k] > 1e-6}
    targets = {"pelvis": np.asarray(points["pelvis"]) * root_ratio}
    for parent, child in TREE:
        key = segment_key(parent, child)
        if child in points and parent in targets and key in ratios:
            targets[child] = targets[parent] + ratios[key] * (points[child] - points[parent])
    return targets, ratios, root_ratio
