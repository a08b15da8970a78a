"""Conformance checks that any plugin's tests can call.

::

    from pipeline.testing import check_plugin_class, check_artifact_roundtrip

    def test_my_extractor_conforms():
        check_plugin_class(MyExtractor)
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.artifacts import Artifact
from pipeline.config import build_options
from pipeline.plugins import _NAME
from pipeline.stages import STAGE_BASES, StagePlugin
from pipeline.store import Provenance, content_hash, load_artifact, npz_bytes, save_artifact


def check_plugin_class(cls: type[StagePlugin]) -> None:
    """A stage class is well formed: base class, name, version, Config with typed defaults, docstring."""
    assert cls.stage in STAGE_BASES, f"{cls.__qualname__}.stage {cls.stage!r} is not a stage"
    assert issubclass(cls, STAGE_BASES[cls.stage]), f"{cls.__qualname__} must subclass {STAGE_BASES[cls.stage]}"
    assert isinstance(cls.name, str) and _NAME.match(cls.name), f"bad plugin name {cls.name!r}"
    assert isinstance(cls.version, str) and cls.version, f"{cls.__qualname__}.version must be a string"
    assert cls.describe(), f"{cls.__qualname__} needs a docstring (its first line is shown by `synergy plugins`)"
    assert dataclasses.is_dataclass(cls.Config), f"{cls.__qualname__}.Config must be a dataclass"
    hints = typing.get_type_hints(cls.Config)
    for f in dataclasses.fields(cls.Config):
        assert f.name in hints, f"{cls.__qualname__}.Config.{f.name} needs a type hint"
    # __init__ only stores the config; defaults (if complete) round-trip through the config builder
    required = [f for f in dataclasses.fields(cls.Config)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if not required:
        cfg = cls.Config()
        table = {f.name: _to_toml(getattr(cfg, f.name)) for f in dataclasses.fields(cls.Config)}
        rebuilt = build_options(cls.Config, {k: v for k, v in table.items() if v is not None},
                                cls.stage, cls.name)
        assert rebuilt == cfg, f"{cls.__qualname__}.Config does not round-trip through TOML values"
        instance = cls(cfg)
        assert instance.config is cfg, f"{cls.__qualname__}.__init__ must store the config unchanged"


def _to_toml(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return list(value)
    return value


def check_artifact_roundtrip(artifact: Artifact, folder: Path) -> Artifact:
    """Save and load ``artifact``; the loaded one equals it field by field and hashes the same."""
    save_artifact(artifact, folder, Provenance(stage="test", plugin="test", plugin_version="0"))
    loaded = load_artifact(folder)
    assert type(loaded) is type(artifact)
    for f in dataclasses.fields(artifact):
        a, b = getattr(artifact, f.name), getattr(loaded, f.name)
        if isinstance(a, np.ndarray):
            assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, f.name
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f"{f.name} changed on round trip"
        else:
            assert a == b, f"{f.name}: {a!r} != {b!r} after round trip"
    assert content_hash(loaded) == content_hash(artifact)
    return loaded


def check_deterministic(make: Callable[[], Artifact]) -> Artifact:
    """Two calls of ``make`` (same config, same seed) give identical artifacts, byte for byte."""
    first, second = make(), make()
    assert content_hash(first) == content_hash(second), "same config and seed gave different artifacts"
    arrays = {f.name: getattr(first, f.name) for f in first.array_fields() if getattr(first, f.name) is not None}
    arrays2 = {f.name: getattr(second, f.name) for f in second.array_fields() if getattr(second, f.name) is not None}
    assert npz_bytes(arrays) == npz_bytes(arrays2)
    return first


def kinematics_disagreement(robot: Any, samples: int = 100, seed: int = 7) -> tuple[float, float]:
    """Worst |CoM| and |body position| difference [m] between Pinocchio and MuJoCo over random configurations.

    Every robot description should give ~1e-15: both libraries read the same MJCF.
    """
    import mujoco

    model = robot.mj_model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.description.base_body)
    worst_com = worst_body = 0.0
    for _ in range(samples):
        q = robot.random_q(rng)
        data.qpos[:] = robot.mj_qpos(q)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        worst_com = max(worst_com, float(np.max(np.abs(robot.com(q) - data.subtree_com[base]))))
        bodies = robot.body_positions(q)
        missing = {model.body(b).name for b in range(1, model.nbody)} - set(bodies)
        assert not missing, f"MuJoCo bodies without a Pinocchio frame: {sorted(missing)}"
        for b in range(1, model.nbody):
            worst_body = max(worst_body, float(np.max(np.abs(bodies[model.body(b).name] - data.xpos[b]))))
    return worst_com, worst_body


def standing_height(robot: Any, sole_frame: str | None = None) -> float:
    """Height [m] at q = 0: the top of the highest robot geom (its bounding sphere) above the sole (default: the
    left sole site of robot.toml [feet])."""
    import mujoco

    model = robot.mj_model
    q0 = robot.q([0, 0, 0], [1, 0, 0, 0], np.zeros(robot.n))
    sole = robot.description.feet.left_sole_site if sole_frame is None else sole_frame
    sole_z = robot.frame_placement(sole, q0)[0][2]
    data = mujoco.MjData(model)
    data.qpos[:] = robot.mj_qpos(q0)
    mujoco.mj_forward(model, data)
    top = max(data.geom_xpos[g][2] + model.geom_rbound[g] for g in range(model.ngeom) if model.geom_bodyid[g] != 0)
    return float(top - sole_z)


def rollout_com_zmp_disagreement(robot: Any, rollout: Any, keep: Any = None) -> tuple[float, float]:
    """How far a Rollout's logged CoM and ZMP are from an independent computation from its logged states.

    Returns (largest |CoM − Pinocchio's CoM of the logged configuration| [m], 95th percentile of |contact ZMP −
    cart-table ZMP (eq. B.9) of the logged CoM, accelerations by central differences| [m]) over the samples
    selected by the boolean mask ``keep`` (default: all with a finite ZMP). The cart-table model ignores
    angular momentum and external forces, so pick quiet stretches for the ZMP.
    """
    from pipeline.control.point_mass_zmp import zmp_cart_table

    com = np.array([robot.com(robot.q(rollout.base_pos[t], rollout.base_quat[t], rollout.joint_pos[t]))
                    for t in range(len(rollout.time))])
    com_err = float(np.max(np.abs(com - rollout.com)))
    dt = float(np.median(np.diff(rollout.time)))
    acc = np.gradient(np.gradient(rollout.com, dt, axis=0), dt, axis=0)
    cart = np.array([zmp_cart_table(rollout.com[t], acc[t]) for t in range(len(rollout.time))])
    mask = np.all(np.isfinite(rollout.zmp), axis=1) if keep is None else np.asarray(keep, dtype=bool)
    err = np.linalg.norm(cart[mask, :2] - rollout.zmp[mask], axis=1)
    return com_err, float(np.percentile(err, 95))
