"""What a worker does for one clip: build its run config, run ingest → retarget (→ features) with the
:class:`~pipeline.runner.Runner`, write ``manifest.json``, and send back a small summary row.

The same :func:`process_clip` is submitted to the local process pool and to Dask. It never raises for a
bad clip: the error comes back as ``status = "failed"`` with the one-line message.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import json
import os
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.artifacts import Artifact, Motion, RobotTrajectory
from pipeline.batch.clips import Clip, choose_ingest, clip_suffix, safe_clip_id
from pipeline.batch.forkserver import THREAD_VARS as THREAD_VARS
from pipeline.batch.forkserver import single_thread_env as single_thread_env
from pipeline.config import RunPlan, StageConfig, parse_config
from pipeline.errors import ConfigError, SynergyError
from pipeline.plugins import Registry, build_registry, discover
from pipeline.resources import DEFAULT_ROBOT
from pipeline.runner import Runner
from pipeline.stages import Ingester, StageContext
from pipeline.store import canonical_json, file_sha256, hash_text, write_text_atomic

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "synergy.batch-clip/1"
CLIP_STAGES = ("ingest", "retarget", "features")
BATCH_KEYS = ("max_frames", "plugin_modules", "ingest", "clip_features")


def batch_table(config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[batch]`` table of a batch config, checked."""
    table = dict(config.get("batch", {}))
    for key in table:
        if key not in BATCH_KEYS:
            raise ConfigError(f"[batch] unknown key {key!r}; allowed keys: {', '.join(BATCH_KEYS)}",
                              table="batch", key=key)
    mf = table.get("max_frames", 0)
    if isinstance(mf, bool) or not isinstance(mf, int) or mf < 0:
        raise ConfigError(f"[batch] max_frames must be a non-negative int (0 = keep every frame), got {mf!r}",
                          table="batch", key="max_frames")
    return table


@functools.lru_cache(maxsize=4)
def batch_registry(modules: tuple[str, ...] = ()) -> Registry:
    """The installed plugins plus the modules named in ``[batch] plugin_modules`` (imported in every worker)."""
    extra = []
    for name in modules:
        try:
            extra.append((f"batch:{name}", importlib.import_module(name), name))
        except ImportError as exc:
            raise ConfigError(f"[batch] plugin_modules: cannot import {name!r} ({exc}); it must be importable "
                              "in every worker", module=name) from None
    return build_registry([*discover(), *extra])


def registry_for(config: Mapping[str, Any]) -> Registry:
    return batch_registry(tuple(batch_table(config).get("plugin_modules", ())))


def warm_worker(config: Mapping[str, Any]) -> None:
    """What a pool worker does before its first clip (issue #24): import the plugins (the registry) and load the
    run's robot (Pinocchio, MuJoCo), so that the first clip does not pay for them and they are loaded while the
    main process still finds and checks the clips. A config error is left for the clips to report."""
    try:
        registry_for(config)
        from pipeline.robot import load_robot

        load_robot(str(dict(config.get("run", {})).get("robot", DEFAULT_ROBOT)))
    except SynergyError:
        return


def clip_run_config(clip: Clip, config: Mapping[str, Any], out_dir: Path, registry: Registry) -> RunPlan:
    """The run config of one clip: the batch config's stage tables, ``[ingest] source`` set to the clip.

    The ingest plugin is the config's one when it reads the clip's suffix; otherwise the first installed
    plugin that does, keeping only the config's ingest keys that plugin also has, then the keys of
    ``[batch.ingest.<plugin>]``.
    """
    batch = batch_table(config)
    settings = dict(config.get("run", {}))
    raw: dict[str, Any] = {"run": {"robot": settings.get("robot", DEFAULT_ROBOT), "seed": settings.get("seed", 0),
                                   "name": clip.id, "output": str(out_dir / "clips")}}
    ingest = dict(config.get("ingest", {}))
    configured = ingest.pop("plugin", None)
    ingest.pop("source", None)
    plugin = choose_ingest(clip.suffix, configured, registry)
    if plugin != configured:
        fields = {f.name for f in dataclasses.fields(registry.get("ingest", plugin).cls.Config)}
        ingest = {k: v for k, v in ingest.items() if k in fields}
    ingest.update(batch.get("ingest", {}).get(plugin, {}))
    raw["ingest"] = {"plugin": plugin, "source": str(clip.path), **ingest}
    if "retarget" not in config:
        raise ConfigError("a batch config needs a [retarget] table (e.g. plugin = \"riley\")", table="retarget")
    raw["retarget"] = dict(config["retarget"])
    if "features" in config and batch.get("clip_features", True):
        raw["features"] = {k: v for k, v in config["features"].items() if k != "input"}
    return parse_config(raw, registry)


def config_hash(config: RunPlan, max_frames: int) -> str:
    stages = {s: sc.config_hash(config.settings) for s, sc in config.stages.items()}
    return hash_text(canonical_json({"schema": MANIFEST_SCHEMA, "stages": stages, "max_frames": max_frames}))


def read_manifest(run_dir: Path) -> dict[str, Any] | None:
    """The clip's manifest, or None when it is missing or not a JSON object (the clip is then redone)."""
    try:
        manifest = json.loads((run_dir / MANIFEST).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return manifest if isinstance(manifest, dict) and isinstance(manifest.get("row", {}), dict) else None


def is_done(manifest: Mapping[str, Any] | None, source_sha: str, chash: str, run_dir: Path) -> bool:
    """A clip is done when its manifest says ok for the same source bytes and config, and its folders exist."""
    if manifest is None or manifest.get("status") != "ok":
        return False
    if manifest.get("source_sha256") != source_sha or manifest.get("config_hash") != chash:
        return False
    return all((run_dir / d / "arrays.npz").is_file() for d in manifest.get("stage_dirs", []))


class BatchRunner(Runner):
    """A Runner that trims the ingested motion to ``max_frames`` (recorded in ``Motion.repairs``)."""

    def __init__(self, config: RunPlan, max_frames: int = 0, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        self.max_frames = max_frames

    def _call(self, impl: Any, sc: StageConfig, inputs: dict[str, tuple[Artifact, str] | None],
              ctx: StageContext) -> Artifact:
        out = super()._call(impl, sc, inputs, ctx)
        if isinstance(impl, Ingester) and isinstance(out, Motion) and 0 < self.max_frames < len(out.markers):
            n = self.max_frames
            repairs = {**out.repairs, "max_frames": {"kept": n, "of": len(out.markers),
                                                     "by": "synergy batch (first frames kept)"}}
            out = dataclasses.replace(out, markers=out.markers[:n], valid=out.valid[:n], repairs=repairs,
                                      joint_pos=None if out.joint_pos is None else out.joint_pos[:n])
        return out


def _one_line(exc: BaseException) -> str:
    text = str(exc) if isinstance(exc, SynergyError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


def _row(clip: Clip, plugin: str, result_stages: list[Any], seconds: float) -> dict[str, Any]:
    row: dict[str, Any] = {"clip": clip.id, "format": f"{plugin} ({clip.suffix})", "source": str(clip.path)}
    for s in result_stages:
        if isinstance(s.artifact, Motion):
            row["frames_source"] = int(s.artifact.repairs.get("max_frames", {}).get("of", len(s.artifact.markers)))
        if isinstance(s.artifact, RobotTrajectory):
            rep = s.artifact.report
            row.update(frames=s.artifact.n_frames, duration_s=(s.artifact.n_frames - 1) / s.artifact.rate,
                       keypoint_rms_m=rep.get("keypoint_rms_m"), worst_keypoint=rep.get("worst_keypoint"),
                       worst_keypoint_rms_m=rep.get("worst_keypoint_rms_m"),
                       foot_skate_mean_mm=rep.get("foot_skate_mean_mm"),
                       penetration_max_mm=rep.get("penetration_max_mm"),
                       joint_limit_violations=rep.get("joint_limit_violations"))
    row["seconds"] = round(seconds, 3)
    return row


def process_clip(clip_path: str | Path, config_dict: Mapping[str, Any], out_dir: str | Path,
                 clip_id: str | None = None) -> dict[str, Any]:
    """Process one clip into ``<out_dir>/clips/<clip_id>``; return its summary row (never raises for bad input).

    The row's ``seconds`` is the clip's wall time in the worker, ``cpu_seconds`` the worker process's CPU time
    for it (what the clip costs whatever else the machine runs; issue #24's cost model)."""
    from threadpoolctl import threadpool_limits

    started, cpu_started = time.perf_counter(), time.process_time()
    path, out = Path(clip_path), Path(out_dir)
    clip = Clip(id=safe_clip_id(clip_id or path.stem), path=path, suffix=clip_suffix(path))
    run_dir = out / "clips" / clip.id
    base: dict[str, Any] = {"clip": clip.id, "source": str(path), "format": clip.suffix, "run_dir": str(run_dir),
                            "worker_pid": os.getpid()}
    max_frames = int(batch_table(config_dict).get("max_frames", 0))
    try:
        with threadpool_limits(limits=1):
            config = clip_run_config(clip, config_dict, out, registry_for(config_dict))
            source_sha, chash = file_sha256(path), config_hash(config, max_frames)
            old = read_manifest(run_dir)
            if is_done(old, source_sha, chash, run_dir):
                assert old is not None
                return {**old["row"], "status": "ok", "reused": True, "run_dir": str(run_dir)}
            plugin = config.stages["ingest"].plugin.name
            base["format"] = f"{plugin} ({clip.suffix})"
            runner = BatchRunner(config, max_frames=max_frames, force=run_dir.exists(), show_progress=False,
                                 log=lambda line: None)
            result = runner.run()
    except Exception as exc:
        if os.environ.get("SYNERGY_DEBUG"):
            traceback.print_exc()
        row = {**base, "status": "failed", "error": _one_line(exc), "seconds": round(time.perf_counter() - started, 3),
               "cpu_seconds": round(time.process_time() - cpu_started, 3)}
        _write_manifest(run_dir, {"status": "failed", "row": row, "max_frames": max_frames})
        return {**row, "reused": False}
    row = {**base, **_row(clip, plugin, result.stages, time.perf_counter() - started), "status": "ok", "error": "",
           "cpu_seconds": round(time.process_time() - cpu_started, 3)}
    _write_manifest(run_dir, {"status": "ok", "source_sha256": source_sha, "config_hash": chash,
                              "max_frames": max_frames, "run_dir": str(run_dir), "row": row,
                              "stage_dirs": [s.folder.name for s in result.stages]})
    return {**row, "reused": False}


def _write_manifest(run_dir: Path, manifest: dict[str, Any]) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    payload = {"schema": MANIFEST_SCHEMA, **manifest, "written_at": time.strftime("%Y-%m-%dT%H:%M:%S")}
    write_text_atomic(run_dir / MANIFEST, json.dumps(payload, indent=2, sort_keys=True, default=str) + "\n")
