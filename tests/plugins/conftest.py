"""Fixtures shared by the plugin tests."""

from __future__ import annotations

import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.c3d_ingest import C3dIngester
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip


def _retarget(ingester, path) -> RobotTrajectory:
    motion = ingester(ingester.Config(plot=False)).read(path, StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext())


@pytest.fixture(scope="session")
def walks() -> dict[str, RobotTrajectory]:
    """The two walks retargeted to HOAP-2 by riley (once per test session)."""
    return {"pig_walk": _retarget(C3dIngester, clip("btk_pig_fullbody_walk.c3d")),
            "bvh_walk": _retarget(BvhIngester, clip("cmu_12_01_walk.bvh"))}
