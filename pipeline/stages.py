"""Stage interfaces: one abstract class per stage kind, implemented by plugins.

An implementation is a class with a unique ``name``, a ``Config`` dataclass (the keys of its TOML
table; ``__init__`` only stores it), and the stage method. Stages are pure: artifacts in, artifact
out. Extra files a person wants to look at (plots, videos) go into ``ctx.extras_dir``; the runner
moves them into the stage folder together with the artifact, atomically.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from pipeline.artifacts import FeatureBasis, FeatureSpace, Motion, Policy, RobotTrajectory, Rollout
from pipeline.progress import counter, progress

if TYPE_CHECKING:
    from pipeline.robot import Robot

STAGES: tuple[str, ...] = ("ingest", "retarget", "features", "select", "learn", "execute")

T = TypeVar("T")


@dataclass(frozen=True)
class NoConfig:
    """Config of a plugin that takes no options."""


@dataclass
class StageContext:
    """What a stage may use besides its input artifacts: the robot, the seed, a place for extras."""

    robot_name: str = "hoap2"
    seed: int = 0
    extras_dir: Path | None = None
    show_progress: bool = True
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
        return progress(items, total=total, desc=desc, enabled=self.show_progress)

    def counter(self, total: int, initial: int = 0, desc: str = "") -> Any:
        """A progress counter (``with ctx.counter(n) as bar: bar.update(k)``); silent off a terminal."""
        return counter(total, initial=initial, desc=desc, enabled=self.show_progress)

    def extra_path(self, name: str) -> Path | None:
        """Path for an extra output file, or None when the caller keeps no extras."""
        if self.extras_dir is None:
            return None
        self.extras_dir.mkdir(parents=True, exist_ok=True)
        return self.extras_dir / name


class StagePlugin(ABC):
    """Common part of every stage implementation."""

    stage: ClassVar[str]
    name: ClassVar[str]
    version: ClassVar[str] = "0"
    Config: ClassVar[type[Any]] = NoConfig

    def __init__(self, config: Any | None = None) -> None:
        self.config = self.Config() if config is None else config

    @classmethod
    def describe(cls) -> str:
        doc = (cls.__doc__ or "").strip().splitlines()
        return doc[0] if doc else ""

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

    @abstractmethod
    def retarget(self, motion: Motion, ctx: StageContext) -> RobotTrajectory: ...


class FeatureExtractor(StagePlugin):
    """Fits a linear feature basis to one or many trajectories."""

    stage = "features"

    @abstractmethod
    def extract(self, trajectories: Sequence[RobotTrajectory], ctx: StageContext) -> FeatureBasis: ...


class Selector(StagePlugin):
    """Chooses a feature space (its size M) for a task."""

    stage = "select"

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
