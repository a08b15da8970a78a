"""Runs the stages of a run config in order. All disk I/O of a run happens here.

Layout: ``<output>/<name>/config.toml`` (the resolved config), ``NN_<stage>/`` per stage (artifact +
extras, written atomically), ``run.json`` (summary). A run folder that exists is an error unless
``force`` (rerun and replace) or ``resume`` (skip stages whose config and inputs are unchanged); an
existing folder that is not a synergy run folder is never written. While a run writes its folder it holds
``<run folder>/.lock`` (a second run on the folder is refused at once) and first removes the temporaries
that killed writers left there. A stage's checkpoints (``NN_<stage>.checkpoint/``, :mod:`pipeline.checkpoints`)
are no temporaries: an interrupted run keeps them, ``resume`` continues the stage from them when its config and
inputs are unchanged, and a finished stage's are copied into its folder and removed.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from pipeline.artifacts import Artifact, FeatureBasis, FeatureSpace, Motion, Policy, RobotTrajectory
from pipeline.checkpoints import SUFFIX as CHECKPOINT_SUFFIX
from pipeline.checkpoints import StageCheckpoint, StageInterrupted
from pipeline.config import RunPlan, StageConfig
from pipeline.errors import ConfigError, OutputError, RunExistsError, StageError, SynergyError
from pipeline.locks import folder_lock
from pipeline.redaction import public_options
from pipeline.stages import STAGE_DIRS as STAGE_DIRS  # re-exported: report, batch and tests use it
from pipeline.stages import (
    STAGES,
    Executor,
    FeatureExtractor,
    Ingester,
    Learner,
    Retargeter,
    Selector,
    StageContext,
)
from pipeline.store import (
    Provenance,
    atomic_folder,
    content_hash,
    file_sha256,
    is_stale_temp,
    load_artifact,
    read_meta,
    write_artifact_files,
)
from pipeline.store import write_text_atomic as write_text_atomic  # re-exported: report and batch use it


@dataclass
class StageResult:
    stage: str
    plugin: str
    folder: Path
    artifact: Artifact
    skipped: bool
    seconds: float
    content_hash: str

    def as_dict(self) -> dict[str, Any]:
        from pipeline.gaps import motion_summary  # SciPy: only when a motion is summarised

        details = {"motion": motion_summary(self.artifact)} if isinstance(self.artifact, Motion) else {}
        return {**details, "stage": self.stage, "plugin": self.plugin, "folder": str(self.folder),
                "skipped": self.skipped, "seconds": round(self.seconds, 3),
                "content_hash": self.content_hash, "artifact": self.artifact.summary(),
                "extras": sorted(p.name for p in self.folder.iterdir()
                                 if p.name not in ("arrays.npz", "meta.json"))}


@dataclass
class RunResult:
    run_dir: Path
    stages: list[StageResult] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"ok": True, "run_dir": str(self.run_dir), "stages": [s.as_dict() for s in self.stages]}

    def artifact(self, stage: str) -> Artifact:
        for result in self.stages:
            if result.stage == stage:
                return result.artifact
        raise KeyError(stage)


LOCK_FILE = ".lock"
RUN_MARKERS = ("config.toml", "run.json", "manifest.json")
"""Files only a synergy run folder holds (manifest.json: a batch clip's)."""


def check_run_folder(run_dir: Path) -> None:
    """Refuse to write into an existing folder that is not a synergy run folder (and not empty), or through a
    link (a run folder is a real folder inside ``output``)."""
    if run_dir.is_symlink():
        raise RunExistsError(f"{run_dir} is a link; a run writes only into a real folder inside [run] output: remove "
                             "the link or set another [run] name", path=str(run_dir))
    entries = [p.name for p in run_dir.iterdir()] if run_dir.is_dir() else [run_dir.name]
    ours = set(RUN_MARKERS) | set(STAGE_DIRS.values())
    if entries and not ours & set(entries):
        raise RunExistsError(
            f"{run_dir} exists and is not a synergy run folder (no config.toml or stage folders); --force and "
            "--resume only replace synergy runs: set another [run] name or output", path=str(run_dir))


def clean_stale_temps(run_dir: Path) -> list[str]:
    """Remove the temporaries that killed writers left in ``run_dir`` (call only while holding its lock)."""
    stale = sorted(p.name for p in run_dir.iterdir() if is_stale_temp(p.name))
    for name in stale:
        path = run_dir / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return stale


class Runner:
    """Runs a :class:`RunPlan`. ``log`` receives one line per stage (stderr by default)."""

    def __init__(self, config: RunPlan, *, force: bool = False, resume: bool = False,
                 show_progress: bool = True, log: Callable[[str], None] | None = None) -> None:
        if force and resume:
            raise ConfigError("--force and --resume exclude each other: --force reruns every stage, "
                              "--resume skips unchanged ones")
        self.config = config
        self.force = force
        self.resume = resume
        self.show_progress = show_progress
        self.log = log or (lambda line: print(line, file=sys.stderr))
        self._produced: dict[str, tuple[Artifact, str]] = {}

    @property
    def run_dir(self) -> Path:
        return self.config.run_dir

    def run(self) -> RunResult:
        run_dir = self.run_dir
        if run_dir.exists() and not (self.force or self.resume):
            kept = sorted(p.name for p in run_dir.glob("*" + CHECKPOINT_SUFFIX)) if run_dir.is_dir() else []
            held = f" (it holds the checkpoint {kept[0]} of an interrupted stage)" if kept else ""
            raise RunExistsError(
                f"run folder {run_dir} exists{held}; pass --resume to skip unchanged stages"
                f"{' and continue from the checkpoint' if kept else ''}, --force to rerun "
                "and replace it, or set another [run] name", path=str(run_dir))
        self._check_sources()
        created = not run_dir.exists()
        if not created:
            check_run_folder(run_dir)
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError.from_os(exc, run_dir, "create") from None
        with folder_lock(run_dir / LOCK_FILE, wait=False, what=f"run folder {run_dir}"):
            try:
                clean_stale_temps(run_dir)
                return self._run_all(run_dir)
            except BaseException:
                kept = [n for d in STAGE_DIRS.values() for n in (d, d + CHECKPOINT_SUFFIX)]
                if created and not any((run_dir / n).exists() for n in kept):
                    shutil.rmtree(run_dir, ignore_errors=True)  # a new run that produced nothing leaves nothing
                raise

    def _run_all(self, run_dir: Path) -> RunResult:
        write_text_atomic(run_dir / "config.toml", tomli_w.dumps(self.config.as_toml_dict()))
        result = RunResult(run_dir=run_dir)
        todo = [s for s in STAGES if s in self.config.stages]
        for i, stage in enumerate(todo, start=1):
            sc = self.config.stages[stage]
            stage_result = self._run_stage(sc, run_dir / STAGE_DIRS[stage])
            state = "unchanged, skipped" if stage_result.skipped else f"done in {stage_result.seconds:.1f} s"
            self.log(f"[{i}/{len(todo)}] {stage} ({sc.plugin.name}): {state} -> {stage_result.folder}")
            result.stages.append(stage_result)
        if self.force:  # stage folders of this run's earlier configs (artifact folders only)
            for stage, dirname in STAGE_DIRS.items():
                old = run_dir / dirname
                if stage not in self.config.stages and old.is_dir() and not old.is_symlink() \
                        and (old / "meta.json").is_file():
                    shutil.rmtree(old)
        write_text_atomic(run_dir / "run.json", json.dumps(result.as_dict(), indent=2) + "\n")
        return result

    # -- inputs -----------------------------------------------------------------------------------
    def _check_sources(self) -> None:
        """Fail before anything is written when a named input file or artifact folder is missing."""
        for sc in self.config.stages.values():
            if sc.source is not None and not Path(sc.source).exists():
                raise ConfigError(f"[ingest] source {sc.source} does not exist; fix the path (relative "
                                  "paths are taken from the current folder)", path=sc.source)
            for folder in sc.inputs:
                read_meta(Path(folder))

    def _loaded(self, folder: str, expect: type[Artifact] | tuple[type[Artifact], ...]
                ) -> tuple[Artifact, str]:
        artifact = load_artifact(Path(folder), expect)
        return artifact, content_hash(artifact)

    def _need(self, sc: StageConfig, producer: str, expect: type[Artifact]) -> tuple[Artifact, str]:
        if sc.inputs:
            return self._loaded(sc.inputs[0], expect)
        if producer in self._produced:
            return self._produced[producer]
        raise ConfigError(
            f"[{sc.stage}] needs a {expect.KIND}: add a [{producer}] table to the config or set "
            f"`input = \"runs/<run>/{STAGE_DIRS[producer]}\"` in [{sc.stage}]", table=sc.stage)

    def _run_stage(self, sc: StageConfig, folder: Path) -> StageResult:
        settings = self.config.settings
        inputs: dict[str, tuple[Artifact, str] | None] = {}
        sources: dict[str, str] = {}
        if sc.stage == "ingest":
            assert sc.source is not None
            sources["source"] = file_sha256(Path(sc.source))
        elif sc.stage == "retarget":
            inputs["motion"] = self._need(sc, "ingest", Motion)
        elif sc.stage == "features":
            if sc.inputs:
                for j, path in enumerate(sc.inputs):
                    inputs[f"trajectory_{j}"] = self._loaded(path, RobotTrajectory)
            else:
                inputs["trajectory_0"] = self._need(sc, "retarget", RobotTrajectory)
        elif sc.stage == "select":
            inputs["basis"] = self._need(sc, "features", FeatureBasis)
            if len(sc.inputs) > 1:
                for j, path in enumerate(sc.inputs[1:]):
                    inputs[f"trajectory_{j}"] = self._loaded(path, RobotTrajectory)
            elif "retarget" in self._produced:
                inputs["trajectory_0"] = self._produced["retarget"]
        elif sc.stage == "learn":
            if sc.inputs:
                inputs["space"] = self._loaded(sc.inputs[0], FeatureSpace)
            elif "select" in self._produced:
                inputs["space"] = self._produced["select"]
        elif sc.stage == "execute":
            accepts = getattr(sc.plugin.cls, "accepts", ("robot_trajectory", "policy"))
            if sc.inputs:
                kinds = tuple(k for k in (RobotTrajectory, Policy, FeatureSpace) if k.KIND in accepts)
                inputs["item"] = self._loaded(sc.inputs[0], kinds)
            else:  # the latest upstream artifact this executor can run: policy, feature space, trajectory
                for producer, kind in (("learn", Policy), ("select", FeatureSpace), ("retarget", RobotTrajectory)):
                    if producer in self._produced and kind.KIND in accepts:
                        inputs["item"] = self._produced[producer]
                        break
        input_hashes = {**sources, **{k: v[1] for k, v in inputs.items() if v is not None}}
        config_hash = sc.config_hash(settings)

        checkpoint = StageCheckpoint.beside(folder, {
            "stage": sc.stage, "plugin": sc.plugin.name, "plugin_version": sc.plugin.version,
            "config_hash": config_hash, "input_hashes": input_hashes})
        if self.resume and (folder / "meta.json").is_file():
            meta = read_meta(folder)
            if meta.get("config_hash") == config_hash and meta.get("input_hashes") == input_hashes:
                artifact = load_artifact(folder)
                chash = content_hash(artifact)
                self._produced[sc.stage] = (artifact, chash)
                if checkpoint.matches():  # left by a run killed after the swap: the folder holds its copy
                    checkpoint.remove()
                return StageResult(sc.stage, sc.plugin.name, folder, artifact, True, 0.0, chash)

        impl = sc.plugin.cls(sc.options)
        aside = checkpoint.prepare(use=self.resume)
        if aside is not None:
            why = "another config or input" if self.resume else "no --resume"
            self.log(f"{sc.stage}: checkpoint {checkpoint.folder} not used ({why}); kept as {aside}")
        resumed = bool(checkpoint.files())
        if resumed:
            self.log(f"{sc.stage}: continuing from the checkpoint in {checkpoint.folder}")
        started = time.perf_counter()
        with atomic_folder(folder) as tmp:
            ctx = StageContext(robot_name=settings.robot, seed=settings.seed, extras_dir=tmp,
                               show_progress=self.show_progress, checkpoints=checkpoint)
            artifact = self._checkpointed_call(impl, sc, inputs, ctx, checkpoint)
            checkpoint.copy_into(tmp)
            provenance = Provenance(stage=sc.stage, plugin=sc.plugin.name,
                                    plugin_version=sc.plugin.version, config_hash=config_hash,
                                    input_hashes=input_hashes,
                                    extra={"options": public_options(sc.options), "source": sc.source,
                                           "inputs": list(sc.inputs),
                                           **({"resumed_from_checkpoint": True} if resumed else {})})
            meta = write_artifact_files(artifact, tmp, provenance)
        checkpoint.remove()
        seconds = time.perf_counter() - started
        self._produced[sc.stage] = (artifact, meta["content_hash"])
        return StageResult(sc.stage, sc.plugin.name, folder, artifact, False, seconds, meta["content_hash"])

    def _checkpointed_call(self, impl: Any, sc: StageConfig, inputs: dict[str, tuple[Artifact, str] | None],
                           ctx: StageContext, checkpoint: StageCheckpoint) -> Artifact:
        """:meth:`_call`; when the stage fails or is interrupted after saving a checkpoint, the error says where the
        checkpoint is kept (Ctrl-C: :class:`StageInterrupted`), and a checkpoint folder without progress is removed."""
        try:
            return self._call(impl, sc, inputs, ctx)
        except BaseException as exc:
            checkpoint.remove_if_empty()
            if not checkpoint.files():
                raise
            if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, StageInterrupted):
                raise StageInterrupted(sc.stage, checkpoint.folder) from exc
            if isinstance(exc, SynergyError) and "checkpoint" not in exc.evidence:
                exc.message += f"; its checkpoint is kept in {checkpoint.folder}: --resume continues from it"
                exc.evidence = {**exc.evidence, "checkpoint": str(checkpoint.folder)}
            raise

    def _call(self, impl: Any, sc: StageConfig, inputs: dict[str, tuple[Artifact, str] | None],
              ctx: StageContext) -> Artifact:
        def art(key: str) -> Any:
            value = inputs.get(key)
            return None if value is None else value[0]

        trajectories: Sequence[Any] = [v[0] for k, v in sorted(inputs.items())
                                       if k.startswith("trajectory_") and v is not None]
        try:
            if isinstance(impl, Ingester):
                assert sc.source is not None
                out: Artifact = impl.read(Path(sc.source), ctx)
            elif isinstance(impl, Retargeter):
                out = impl.retarget(art("motion"), ctx)
            elif isinstance(impl, FeatureExtractor):
                out = impl.extract(trajectories, ctx)
            elif isinstance(impl, Selector):
                out = impl.select(art("basis"), trajectories, ctx)
            elif isinstance(impl, Learner):
                out = impl.learn(art("space"), ctx)
            elif isinstance(impl, Executor):
                out = impl.execute(art("item"), ctx)
            else:  # pragma: no cover - the registry only admits stage subclasses
                raise StageError(f"{impl!r} is not a stage implementation")
        except SynergyError:
            raise
        except Exception as exc:
            raise StageError(f"[{sc.stage}] plugin {sc.plugin.name!r} failed: {type(exc).__name__}: {exc}; "
                             "earlier stages are kept", stage=sc.stage, plugin=sc.plugin.name) from exc
        if not isinstance(out, Artifact):
            raise StageError(f"[{sc.stage}] plugin {sc.plugin.name!r} returned {type(out).__name__}, not an "
                             "artifact", stage=sc.stage)
        return out
