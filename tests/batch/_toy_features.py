"""A small numpy PCA feature extractor, registered through ``[batch] plugin_modules`` in the batch tests
(the project's own ``pca`` plugin is written elsewhere; the batch calls whichever the config names)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.errors import DataError
from pipeline.stages import FeatureExtractor, StageContext


@dataclass(frozen=True)
class ToyPcaConfig:
    components: int = 0
    """Number of components kept; 0 = all."""


class ToyPcaExtractor(FeatureExtractor):
    """PCA by SVD of the centred joint angles of every trajectory (eq. 5.2–5.3)."""

    name = "toy_pca"
    version = "0.0.1"
    Config = ToyPcaConfig
    config: ToyPcaConfig

    def extract(self, trajectories: Sequence[RobotTrajectory], ctx: StageContext) -> FeatureBasis:
        q = np.concatenate([t.joint_pos for t in trajectories])
        mean = q.mean(axis=0)
        _, _s, vt = np.linalg.svd(q - mean, full_matrices=False)
        m = self.config.components or vt.shape[0]
        w = vt[:m].T
        sign = np.sign(w[np.argmax(np.abs(w), axis=0), np.arange(m)])
        w = w * sign
        recon = []
        for k in range(1, m + 1):
            approx = (q - mean) @ w[:, :k] @ w[:, :k].T
            recon.append(float(np.sqrt(np.mean((q - mean - approx) ** 2))))
        return FeatureBasis(method="toy_pca", joint_names=trajectories[0].joint_names, components=w, offset=mean,
                            recon_error=np.array(recon), preprocessing={"centred": True, "frames": len(q)})


class ToyRobotPcaExtractor(ToyPcaExtractor):
    """The toy PCA, for trajectories of the robot's own joints only (as a plugin that reads the robot model would)."""

    name = "toy_robot_pca"

    def extract(self, trajectories: Sequence[RobotTrajectory], ctx: StageContext) -> FeatureBasis:
        from pipeline.robot import load_robot

        robot = load_robot(trajectories[0].robot)
        unknown = sorted(set(trajectories[0].joint_names) - set(robot.joint_names))
        if unknown:
            raise DataError(f"[features] toy_robot_pca: {trajectories[0].robot!r} has no joints {unknown[:3]}")
        return super().extract(trajectories, ctx)


@hookimpl
def synergy_feature_extractors() -> list[type[FeatureExtractor]]:
    return [ToyPcaExtractor, ToyRobotPcaExtractor]
