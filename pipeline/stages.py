"""Stage interfaces: one abstract class per stage kind, implemented by plugins.

An implementation is a class with a unique ``name``, a ``Config`` dataclass (the keys of its TOML
table; ``__init__`` only stores it), and the stage method. Stages are pure: artifacts in, artifact
out. Extra files a person wants to look at (plots, videos) go into ``ctx.extras_dir``; the runner
moves them into the stage folder together with the artifact, atomically. Partial progress that must survive an
interrupted run (a learner's checkpoints) goes to ``ctx.checkpoint_path(name)`` (:mod:`pipeline.checkpoints`).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from pipeline.resources import DEFAULT_ROBOT

if TYPE_CHECKING:  # the artifacts (NumPy) are imported by the stages that run, not by `synergy --help`
    from pipeline.artifacts import FeatureBasis, FeatureSpace, Motion, Policy, RobotTrajectory, Rollout
    from pipeline.checkpoints import StageCheckpoint
    from pipeline.robot import Robot

STAGES: tuple[str, ...] = ("ingest", "retarget", "features", "select", "learn", "execute")

STAGE_DIRS: dict[str, str] = {stage: f"{i + 1:02d}_{stage}" for i, stage in enumerate(STAGES)}
"""The stage folders of a run folder: ``NN_<stage>``."""

MAKES: dict[str, str] = {"ingest": "motion", "retarget": "robot_trajectory", "features": "feature_basis",
                         "select": "feature_space", "learn": "policy", "execute": "rollout"}
"""The artifact kind (``Artifact.KIND``) each stage makes: the run's stage graph, checked before a run starts
(:mod:`pipeline.run_graph`) with what each plugin :meth:`~StagePlugin.needs`."""

T = TypeVar("T")


@dataclass(frozen=True)
class NoConfig:
    """Config of a plugin that takes no options."""


@dataclass
class StageContext:
    """What a stage may use besides its input artifacts: the robot, the seed, a place for extras."""

    robot_name: str = DEFAULT_ROBOT
    seed: int = 0
    extras_dir: Path | None = None
    show_progress: bool = True
    checkpoints: StageCheckpoint | None = None
    """The stage's checkpoint folder in its run (set by the runner; None outside a run)."""
    _robot: Robot | None = field(default=None, repr=False)

    @property
    def robot(self) -> Robot:
        """The run's robot, loaded on first use (Pinocchio kinematics, MuJoCo model on demand)."""
        if self._robot is None:
            from pipeline.robot import load_robot

            self._robot = load_robot(self.robot_name)
        return self._robot

    def progress(self, items: Iterable[T], total: int | None = None, desc: str = "") -> Iterator[T]:
        """Wrap long loops: a progress bar on a terminal, silence otherwise."""
        from pipeline.progress import progress

        return progress(items, total=total, desc=desc, enabled=self.show_progress)

    def counter(self, total: int, initial: int = 0, desc: str = "") -> Any:
        """A progress counter (``with ctx.counter(n) as bar: bar.update(k)``); silent off a terminal."""
        from pipeline.progress import counter

        return counter(total, initial=initial, desc=desc, enabled=self.show_progress)

    def extra_path(self, name: str) -> Path | None:
        """Path for an extra output file, or None when the caller keeps no extras."""
        if self.extras_dir is None:
            return None
        self.extras_dir.mkdir(parents=True, exist_ok=True)
        return self.extras_dir / name

    def checkpoint_path(self, name: str) -> Path | None:
        """Path for a checkpoint file that survives an interrupted run (``<run>/NN_<stage>.checkpoint/<name>``), or
        None outside a run. A file there at the start is this stage's own progress under the same config and inputs
        (the run resumes it); write it atomically (a temporary name holding ``.tmp``, then ``os.replace``). When the
        stage finishes, the file is copied into the stage folder and the checkpoint folder removed."""
        return None if self.checkpoints is None else self.checkpoints.path(name)


class StagePlugin(ABC):
    """Common part of every stage implementation."""

    stage: ClassVar[str]
    name: ClassVar[str]
    version: ClassVar[str] = "0"
    Config: ClassVar[type[Any]] = NoConfig
    notable_defaults: ClassVar[tuple[str, ...]] = ()
    """Options whose default surprises (the select task, the mujoco physics mode): a run summary lists them under
    "defaults used" when the config leaves them unset."""

    def __init__(self, config: Any | None = None) -> None:
        self.config = self.Config() if config is None else config

    @classmethod
    def describe(cls) -> str:
        doc = (cls.__doc__ or "").strip().splitlines()
        return doc[0] if doc else ""

    @classmethod
    def needs(cls, options: Any) -> tuple[str, ...]:
        """The artifact kinds (any one of them) this plugin must be given with ``options``, from an upstream stage
        of the run or an ``input`` folder; () when it runs without one. Checked before a run writes anything."""
        return ()

    @classmethod
    def reads(cls, options: Any, robot: str) -> tuple[Path, ...]:
        """Files outside its input artifacts that this plugin reads with ``options`` on ``robot`` (a robot name or
        folder), e.g. data shipped beside a robot.toml or a user's marker-set file; () for none. Their contents enter
        the stage's config hash (:meth:`pipeline.config.StageConfig.config_hash`), so ``--resume`` and a batch's
        reuse of a clip rerun the stage when one changes (or appears or goes)."""
        return ()

    @classmethod
    def config_fields(cls) -> list[dataclasses.Field[Any]]:
        return list(dataclasses.fields(cls.Config))


class Ingester(StagePlugin):
    """Reads a file into a :class:`Motion`. ``suffixes`` lets ``synergy ingest`` pick by extension."""

    stage = "ingest"
    suffixes: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def ingest(self, source: Path, ctx: StageContext) -> Motion: ...

    def read(self, source: Path, ctx: StageContext) -> Motion:
        """Ingest ``source`` and apply the config's gap policy (see :mod:`pipeline.gaps`)."""
        from pipeline.gaps import apply_gap_policy

        return apply_gap_policy(self.ingest(source, ctx), self.config)

    @staticmethod
    def text_lines(source: Path) -> list[str]:
        """The lines of a text mocap file (a UTF-8 BOM dropped, bad bytes replaced); a DataError naming the
        file when it cannot be read."""
        from pipeline.errors import DataError

        try:
            return source.read_text(encoding="utf-8-sig", errors="replace").splitlines()
        except OSError as exc:
            raise DataError.in_file(source, f"cannot read the file ({exc})", "check the path") from None


class Retargeter(StagePlugin):
    """Maps a human :class:`Motion` onto the robot: a :class:`RobotTrajectory`."""

    stage = "retarget"

    @classmethod
    def needs(cls, options: Any) -> tuple[str, ...]:
        return ("motion",)

    @abstractmethod
    def retarget(self, motion: Motion, ctx: StageContext) -> RobotTrajectory: ...

    @classmethod
    def draft_markerset(cls, motion: Motion) -> MarkerSetDraft:
        """A first marker set for ``motion``'s labels (``synergy markerset draft``), for a retargeter that maps
        markers through marker sets; the base class maps none and refuses."""
        from pipeline.errors import PluginError

        raise PluginError(f"retarget plugin {cls.name!r} maps no marker sets, so it cannot draft one; use a "
                          "retargeter that does (--retargeter riley)", plugin=cls.name)


@dataclass(frozen=True)
class MarkerSetDraft:
    """A retargeter's first marker set for a clip: the TOML ``text`` to write, the shipped ``template`` it
    started from, and the ``todo`` keypoints a person must check or fill in."""

    text: str
    template: str
    todo: tuple[str, ...]


class FeatureExtractor(StagePlugin):
    """Fits a linear feature basis to one or many trajectories."""

    stage = "features"

    @classmethod
    def needs(cls, options: Any) -> tuple[str, ...]:
        return ("robot_trajectory",)

    @abstractmethod
    def extract(self, trajectories: Sequence[RobotTrajectory], ctx: StageContext) -> FeatureBasis: ...


class Selector(StagePlugin):
    """Chooses a feature space (its size M) for a task."""

    stage = "select"

    @classmethod
    def needs(cls, options: Any) -> tuple[str, ...]:
        return ("feature_basis",)

    @abstractmethod
    def select(self, basis: FeatureBasis, trajectories: Sequence[RobotTrajectory],
               ctx: StageContext) -> FeatureSpace: ...


class Learner(StagePlugin):
    """Learns a policy for a task, optionally inside a feature space."""

    stage = "learn"

    @abstractmethod
    def learn(self, space: FeatureSpace | None, ctx: StageContext) -> Policy: ...


class Executor(StagePlugin):
    """Runs a policy, a trajectory, or a task in a feature space (or, with no input, whatever its config
    names) and reports. ``accepts`` lists the artifact kinds it can run."""

    stage = "execute"
    accepts: ClassVar[tuple[str, ...]] = ("robot_trajectory", "policy")
    input_required: ClassVar[bool] = False
    """True when the executor cannot run without an input (one of ``accepts``); False when it has a default."""

    @classmethod
    def needs(cls, options: Any) -> tuple[str, ...]:
        return cls.accepts if cls.input_required else ()

    @abstractmethod
    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout: ...


STAGE_BASES: dict[str, type[StagePlugin]] = {
    "ingest": Ingester,
    "retarget": Retargeter,
    "features": FeatureExtractor,
    "select": Selector,
    "learn": Learner,
    "execute": Executor,
}

StageFactory = Callable[[Any], StagePlugin]
