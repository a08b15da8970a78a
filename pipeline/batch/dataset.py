"""The dataset step of a batch: one feature basis over every retargeted clip (:func:`dataset_features`), and its
warm-up while the clips still run (:class:`DatasetWarmup`, issue #24).

The step is a :class:`~pipeline.runner.Runner` over the clips' retarget folders, sorted, so its artifact does not
depend on the order in which the clips finished. It runs in the batch's main process once every clip is back.
In a fresh process most of its CPU time was the feature plugin's first use, not the fit: importing its libraries
(scikit-learn, SciPy, Matplotlib: about 2.2 of its 2.7-3.0 s with ``pca``) and the first plot. The warm-up takes
that off the critical path: a thread of the main process runs the configured feature plugin on a rehearsal
trajectory of :data:`REHEARSAL_FRAMES` frames without extras (the fit's imports), then, when the plugin plots,
draws :func:`rehearse_plot`'s small figure into memory (Matplotlib's imports and first drawing). It no longer
draws the plugin's own plot into a throwaway folder: that cost as much again as the real plot, 0.27 CPU s of the
warm-up's 0.40 s plot part, and left the real one no faster than the small figure does (0.28-0.29 s either way;
in the 2-worker batch the warm-up's CPU is taken from the workers). The batch
starts it as the clips are handed over (:meth:`DatasetWarmup.start_early`, on a made-up trajectory of the run's
robot: :func:`synthetic_trajectory`), while the local pool's forkserver warms up on one core
(:mod:`pipeline.batch.zygote`) and the other is free; what is left of it then shares the cores with the workers.
Where a plugin cannot fit the made-up trajectory (it checks the robot's joint names, say), the warm-up starts again
on the first clip that succeeded (its first frames), as it does when it was not started early. It writes nothing
into the batch and changes no result: the step waits for it and then runs exactly as without it. Between its parts
the thread stops once the clips are all back, so a late warm-up delays the step by one part at most. Its failures
are recorded, never raised (the step itself reports a bad config), and its warnings are not shown (they are the
rehearsal's, on a few frames; the filter is the process's, so a warning of the main thread in those seconds is not
shown either).
"""

from __future__ import annotations

import dataclasses
import threading
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.artifacts import RobotTrajectory
from pipeline.batch.worker import registry_for
from pipeline.config import RunPlan, parse_config
from pipeline.errors import SynergyError
from pipeline.resources import DEFAULT_ROBOT
from pipeline.runner import STAGE_DIRS, Runner
from pipeline.stages import FeatureExtractor, StageContext
from pipeline.store import load_artifact

REHEARSAL_FRAMES = 64
"""Frames of the trajectory that the warm-up fits (the fit's cost is not what it warms)."""
SYNTHETIC_JOINTS = 12
"""Joints of :func:`synthetic_trajectory`."""


def retarget_folders(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The retarget folders of the clips that succeeded, sorted (the dataset step's inputs, in its order)."""
    return sorted(str(Path(r["run_dir"]) / STAGE_DIRS["retarget"]) for r in rows
                  if r.get("status") == "ok" and "run_dir" in r)


def dataset_plan(config: Mapping[str, Any], out_dir: Path, folders: Sequence[str]) -> RunPlan | str:
    """The dataset step's run config (the config's ``[features]`` table, ``pca`` when it has none, over
    ``folders``), or why the step is skipped."""
    registry = registry_for(config)
    table = dict(config.get("features", {}))
    table.pop("input", None)
    if "plugin" not in table:
        if "pca" not in registry.names("features"):
            return "no [features] table and no 'pca' plugin installed"
        table["plugin"] = "pca"
    if not folders:
        return "no clip was retargeted"
    run = dict(config.get("run", {}))
    raw = {"run": {"robot": run.get("robot", DEFAULT_ROBOT), "seed": run.get("seed", 0), "name": "dataset",
                   "output": str(out_dir)}, "features": {**table, "input": list(folders)}}
    return parse_config(raw, registry)


def dataset_features(rows: Sequence[Mapping[str, Any]], config: Mapping[str, Any], out_dir: Path) -> dict[str, Any]:
    """Fit the config's ``[features]`` plugin (``pca`` when there is no table) over all retargeted clips into
    ``<out_dir>/dataset``; a summary dict with ``status`` ok, skipped or failed (and the one-line error)."""
    folders = retarget_folders(rows)
    try:
        plan = dataset_plan(config, out_dir, folders)
        if isinstance(plan, str):
            return {"status": "skipped", "error": plan}
        stage = Runner(plan, resume=True, show_progress=False, log=lambda line: None).run().stages[0]
    except SynergyError as exc:
        return {"status": "failed", "error": " ".join(str(exc).split()), "inputs": len(folders)}
    summary = stage.as_dict()
    return {"status": "ok", "folder": str(stage.folder), "plugin": stage.plugin, "inputs": len(folders),
            "skipped": stage.skipped, "artifact": summary["artifact"], "extras": summary["extras"]}


def rehearsal_trajectory(folder: str | Path, frames: int = REHEARSAL_FRAMES) -> RobotTrajectory:
    """The first ``frames`` frames of the retarget artifact in ``folder``."""
    traj = load_artifact(Path(folder), RobotTrajectory)
    assert isinstance(traj, RobotTrajectory)
    n = min(frames, traj.n_frames)
    return dataclasses.replace(traj, base_pos=traj.base_pos[:n], base_quat=traj.base_quat[:n],
                               joint_pos=traj.joint_pos[:n],
                               fit_error=None if traj.fit_error is None else traj.fit_error[:n])


def synthetic_trajectory(robot: str, frames: int = REHEARSAL_FRAMES, joints: int = SYNTHETIC_JOINTS,
                         seed: int = 0) -> RobotTrajectory:
    """A made-up trajectory of ``robot`` to rehearse the feature plugin on before any clip is back: ``joints``
    joints named ``q0``, ``q1``, ... with seeded random angles (0.3 rad spread), the base still at the origin."""
    rng = np.random.default_rng(seed)
    return RobotTrajectory(robot=robot, joint_names=tuple(f"q{i}" for i in range(joints)), rate=100.0,
                           base_pos=np.zeros((frames, 3)), base_quat=np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
                           joint_pos=rng.normal(0.0, 0.3, (frames, joints)))


def rehearse_plot() -> None:
    """Draw a small figure with what the features plot draws (a log axis with markers, a dashed line, an annotation,
    axis labels, a grid, a legend, a title, the tight layout) with Matplotlib's Agg back end and save it as a PNG with
    metadata into memory: Matplotlib's imports, its font and the PNG writer loaded for the dataset step's plot, for a
    fraction of drawing a real one. Nothing is written and no setting is changed but the back end (Agg, as the
    features plot sets it)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1.6, 1.2))
    ax.semilogy([1, 2, 3], [1.0, 0.3, 0.1], marker="o", ms=3, label="m")
    ax.axhline(0.5, color="k", lw=0.8, ls="--")
    ax.annotate("1°", (1.0, 0.5), textcoords="offset points", xytext=(2, 2), fontsize=8)
    ax.set_xlabel("m")
    ax.set_ylabel("deg")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title("rehearsal")
    fig.tight_layout()
    fig.savefig(io.BytesIO(), format="png", dpi=20, metadata={"Software": "synergy"})
    plt.close(fig)


class DatasetWarmup:
    """The dataset step's warm-up in a thread of the main process (see the module docstring).

    :meth:`start_early` starts it on :func:`synthetic_trajectory`; feed it every row as it comes back
    (:meth:`offer`): it starts on the first clip that succeeded when it has not started yet, or when the early
    one failed. :meth:`finish` stops it between parts, waits for the part it is in and returns what it did:
    ``rehearsal`` (``synthetic`` or the clip), ``started_s`` (after the warm-up object was made), ``ended_s``,
    ``cpu_s`` (its thread's CPU time), ``parts`` done and ``parts_cpu_s`` (each one's CPU time), ``stopped`` (the
    clips were all back before it ended), ``error``, and ``synthetic_error`` where the early one failed and the clip's
    followed.
    """

    def __init__(self, config: Mapping[str, Any], out_dir: Path) -> None:
        self.config, self.out_dir = dict(config), out_dir
        self._made = time.perf_counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.report: dict[str, Any] = {"started": False}

    def offer(self, row: Mapping[str, Any]) -> None:
        """A row came back: the warm-up starts on it if it is the first clip that succeeded and none runs or ran
        (or the early one failed)."""
        if not (row.get("status") == "ok" and "run_dir" in row):
            return
        if self._thread is None:
            self.start(row)
        elif self.report.get("rehearsal") == "synthetic" and "error" in self.report and not self._thread.is_alive():
            error = self.report["error"]
            self.start(row)
            self.report["synthetic_error"] = error

    def start(self, row: Mapping[str, Any]) -> None:
        """Start the warm-up on the clip of ``row`` (a row of a clip that succeeded)."""
        self._begin(retarget_folders([row])[0], str(row.get("clip")))

    def start_early(self) -> None:
        """Start the warm-up now on :func:`synthetic_trajectory` (the config's robot), before any clip is back."""
        if self._thread is None:
            self._begin(None, "synthetic")

    def _begin(self, folder: str | None, rehearsal: str) -> None:
        self.report = {"started": True, "rehearsal": rehearsal, "started_s": round(time.perf_counter() - self._made, 3),
                       "parts": [], "parts_cpu_s": {}, "stopped": False}
        self._thread = threading.Thread(target=self._run, args=(folder,), name="synergy-dataset-warmup",
                                        daemon=True)
        self._thread.start()

    def wait(self) -> dict[str, Any]:
        """Wait until the warm-up has done every part (or failed) and return its report; then :meth:`finish`."""
        if self._thread is not None:
            self._thread.join()
        return dict(self.report)

    def finish(self, wait: bool = True) -> dict[str, Any]:
        """Stop the warm-up between parts, wait for it (unless ``wait`` is False: the batch is being abandoned, and
        the daemon thread ends with the process) and return its report (see the class docstring)."""
        self._stop.set()
        if self._thread is not None and wait:
            self._thread.join()
        return dict(self.report)

    def _run(self, folder: str | None) -> None:
        cpu = time.thread_time()
        try:
            with warnings.catch_warnings():  # a fit of a few frames may warn where the real one would not
                warnings.simplefilter("ignore")
                self._rehearse(folder)
        except Exception as exc:  # a warm-up changes nothing: the dataset step reports real problems
            self.report["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        self.report["cpu_s"] = round(time.thread_time() - cpu, 3)
        self.report["ended_s"] = round(time.perf_counter() - self._made, 3)

    def _rehearse(self, folder: str | None) -> None:
        plan = dataset_plan(self.config, self.out_dir, [folder or str(self.out_dir)])
        if isinstance(plan, str):
            self.report["error"] = plan
            return
        sc = plan.stages["features"]
        impl = sc.plugin.cls(sc.options)
        assert isinstance(impl, FeatureExtractor)
        settings = plan.settings
        traj = rehearsal_trajectory(folder) if folder is not None else synthetic_trajectory(settings.robot)
        if self._stopped():
            return
        self._part("fit", lambda: impl.extract([traj], StageContext(robot_name=settings.robot, seed=settings.seed,
                                                                     show_progress=False)))
        if not getattr(impl.config, "plot", False) or self._stopped():
            return
        self._part("plot", rehearse_plot)

    def _part(self, name: str, work: Callable[[], object]) -> None:
        """Do one part of the warm-up and record it (``parts``) with its thread's CPU time (``parts_cpu_s``)."""
        cpu = time.thread_time()
        work()
        self.report["parts_cpu_s"][name] = round(time.thread_time() - cpu, 3)
        self.report["parts"].append(name)

    def _stopped(self) -> bool:
        if self._stop.is_set():
            self.report["stopped"] = True
        return self._stop.is_set()


__all__ = ["REHEARSAL_FRAMES", "DatasetWarmup", "dataset_features", "dataset_plan", "rehearsal_trajectory",
           "rehearse_plot", "retarget_folders", "synthetic_trajectory"]
